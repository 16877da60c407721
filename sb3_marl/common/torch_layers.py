"""Agent-batched layers: one module holds the weights of every agent, applied with batched matmuls."""

import itertools
import math

import torch as th
from torch import nn


def _uniform_fan_in_(tensor: th.Tensor, fan_in: int) -> None:
    # nn.Linear's default initialisation, U(-1/sqrt(fan_in), 1/sqrt(fan_in)), for each agent separately.
    bound = 1.0 / math.sqrt(fan_in) if fan_in > 0 else 0.0
    nn.init.uniform_(tensor, -bound, bound)


class AgentLinear(nn.Module):
    """
    A linear layer with its own weights for each of ``n_groups`` agents (or critics).

    :param n_groups: number of agents (leading dimension of the weights)
    :param in_features: input size
    :param out_features: output size
    """

    def __init__(self, n_groups: int, in_features: int, out_features: int):
        super().__init__()
        self.n_groups, self.in_features, self.out_features = n_groups, in_features, out_features
        self.weight = nn.Parameter(th.empty(n_groups, in_features, out_features))
        self.bias = nn.Parameter(th.empty(n_groups, 1, out_features))
        _uniform_fan_in_(self.weight, in_features)
        _uniform_fan_in_(self.bias, in_features)

    def forward(self, x: th.Tensor) -> th.Tensor:
        """
        :param x: (n_groups, batch, in_features)
        :return: (n_groups, batch, out_features)
        """
        return th.baddbmm(self.bias, x, self.weight)

    def extra_repr(self) -> str:
        return f"n_groups={self.n_groups}, in_features={self.in_features}, out_features={self.out_features}"


class AgentMlp(nn.Module):
    """
    An MLP per agent, all agents in one call: ``(n_groups, batch, in) -> (n_groups, batch, out)``.

    :param n_groups: number of agents
    :param in_dim: input size
    :param out_dim: output size
    :param net_arch: hidden layer sizes
    :param activation_fn: activation between layers
    :param squash_output: apply ``tanh`` to the output (actors act in [-1, 1])
    """

    def __init__(
        self,
        n_groups: int,
        in_dim: int,
        out_dim: int,
        net_arch: list[int],
        activation_fn: type[nn.Module] = nn.ReLU,
        squash_output: bool = False,
    ):
        super().__init__()
        sizes = [in_dim, *net_arch, out_dim]
        self.layers = nn.ModuleList(AgentLinear(n_groups, i, o) for i, o in itertools.pairwise(sizes))
        self.activation = activation_fn()
        self.squash_output = squash_output

    def forward(self, x: th.Tensor) -> th.Tensor:
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            x = layer(x)
            if i < last:
                x = self.activation(x)
        return th.tanh(x) if self.squash_output else x


class AgentCriticInput(nn.Module):
    """
    The first layer of the agents' critics, for inputs made of a part shared by all agents (the global state,
    the joint action) and a part of each agent's own (its observation, its action).

    The shared part goes through one matrix product for all agents at once: its weight is stored as
    ``(shared_dim, n_groups, out)`` so that ``x @ weight.view(shared_dim, -1)`` needs no copy.

    :param n_groups: number of critics (agents times critics per agent)
    :param shared_dim: size of the input part common to all agents
    :param own_dim: size of each agent's own input part
    :param out_features: output size
    """

    def __init__(self, n_groups: int, shared_dim: int, own_dim: int, out_features: int):
        super().__init__()
        fan_in = shared_dim + own_dim
        self.n_groups, self.out_features = n_groups, out_features
        # A part of size 0 has no weight (the parameter is None).
        self.shared_weight = nn.Parameter(th.empty(shared_dim, n_groups, out_features)) if shared_dim else None
        self.own_weight = nn.Parameter(th.empty(n_groups, own_dim, out_features)) if own_dim else None
        self.bias = nn.Parameter(th.empty(n_groups, 1, out_features))
        for param in (self.shared_weight, self.own_weight, self.bias):
            if param is not None:
                _uniform_fan_in_(param, fan_in)

    def shared(self, x: th.Tensor) -> th.Tensor:
        """
        :param x: (batch, shared_dim), the same for all agents
        :return: (n_groups, batch, out) without the bias
        """
        batch = x.shape[0]
        out = x @ self.shared_weight.view(x.shape[1], -1)  # (batch, n_groups * out)
        return out.view(batch, self.n_groups, self.out_features).transpose(0, 1)

    def forward(self, shared: th.Tensor | None, own: th.Tensor | None) -> th.Tensor:
        """
        :param shared: (batch, shared_dim) or None when ``shared_dim`` is 0
        :param own: (n_groups, batch, own_dim) or None when ``own_dim`` is 0
        :return: (n_groups, batch, out)
        """
        if shared is None:
            return th.baddbmm(self.bias, own, self.own_weight)
        out = self.shared(shared) + self.bias
        return out if own is None else th.baddbmm(out, own, self.own_weight)
