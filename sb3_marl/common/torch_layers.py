"""Agent-batched layers: one module holds the weights of every agent, applied with batched matmuls."""

import functools
import itertools
import math
from collections.abc import Callable, Mapping
from typing import ClassVar

import torch as th
from torch import nn


def uniform_fan_in_(tensor: th.Tensor, fan_in: int) -> None:
    """
    nn.Linear's default initialisation, U(-1/sqrt(fan_in), 1/sqrt(fan_in)), in place: every agent's slice alike (the
    agent-batched layers, and the recurrent cells, which PyTorch initialises so with ``fan_in`` their hidden size).

    :param tensor: the parameter
    :param fan_in: its input size
    """
    bound = 1.0 / math.sqrt(fan_in) if fan_in > 0 else 0.0
    nn.init.uniform_(tensor, -bound, bound)


def full_precision(module: Callable[..., th.Tensor], *inputs: th.Tensor) -> th.Tensor:
    """
    ``module(*inputs)`` in fp32 even inside a bfloat16 autocast region (``precision="bf16"``): the networks' outputs,
    Q-values above all, keep fp32 resolution (bfloat16 resolves a Q of -100 to 0.5). Outside autocast, the call.
    """
    device = inputs[0].device.type
    if not th.is_autocast_enabled(device):
        return module(*inputs)
    with th.autocast(device, enabled=False):
        return module(*(x.float() for x in inputs))


def compute_dtype(x: th.Tensor) -> th.dtype:
    """The dtype autocast computes the products in (``x``'s own outside autocast)."""
    device = x.device.type
    return th.get_autocast_dtype(device) if th.is_autocast_enabled(device) else x.dtype


def agent_parameters(module: nn.Module) -> tuple[list[tuple[nn.Parameter, int]], list[nn.Parameter]]:
    """
    A network's parameters split by whether they hold one slice per agent (or critic, or sharing group).

    The agent-batched layers declare, in ``group_dims``, the dimension of each parameter that indexes the agents;
    any other parameter (FACMAC's mixer, a user's own module) belongs to no agent.

    :param module: the network
    :return: the agent-batched parameters with their agents' dimension, and the other parameters
    """
    batched: list[tuple[nn.Parameter, int]] = []
    other: list[nn.Parameter] = []
    for layer in module.modules():
        dims: Mapping[str, int] = getattr(layer, "group_dims", {})
        for name, param in layer.named_parameters(recurse=False):
            if name in dims:
                batched.append((param, dims[name]))
            else:
                other.append(param)
    return batched, other


class AgentLinear(nn.Module):
    """
    A linear layer with its own weights for each of ``n_groups`` agents (or critics).

    :param n_groups: number of agents (leading dimension of the weights)
    :param in_features: input size
    :param out_features: output size
    """

    group_dims: ClassVar[dict[str, int]] = {"weight": 0, "bias": 0}

    def __init__(self, n_groups: int, in_features: int, out_features: int):
        super().__init__()
        self.n_groups, self.in_features, self.out_features = n_groups, in_features, out_features
        self.weight = nn.Parameter(th.empty(n_groups, in_features, out_features))
        self.bias = nn.Parameter(th.empty(n_groups, 1, out_features))
        uniform_fan_in_(self.weight, in_features)
        uniform_fan_in_(self.bias, in_features)

    def forward(self, x: th.Tensor, n: int | None = None) -> th.Tensor:
        """
        :param x: (n_groups, batch, in_features), or (n, batch, in_features)
        :param n: apply the first ``n`` groups' weights only (None: all)
        :return: (n_groups or n, batch, out_features)
        """
        if n is None:
            return th.baddbmm(self.bias, x, self.weight)
        return th.baddbmm(self.bias[:n], x, self.weight[:n])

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
    """

    def __init__(
        self,
        n_groups: int,
        in_dim: int,
        out_dim: int,
        net_arch: list[int],
        activation_fn: type[nn.Module] = nn.ReLU,
    ):
        super().__init__()
        sizes = [in_dim, *net_arch, out_dim]
        self.layers = nn.ModuleList(AgentLinear(n_groups, i, o) for i, o in itertools.pairwise(sizes))
        self.activation = activation_fn()

    def forward(self, x: th.Tensor, n: int | None = None) -> th.Tensor:
        """
        :param x: (n_groups, batch, in_dim), or (n, batch, in_dim)
        :param n: apply the first ``n`` groups' weights only (None: all)
        :return: (n_groups or n, batch, out_dim)
        """
        for layer in self.layers[:-1]:
            x = self.activation(layer(x, n))
        return full_precision(functools.partial(self.layers[-1], n=n), x)  # fp32 values under bf16 autocast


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

    group_dims: ClassVar[dict[str, int]] = {"shared_weight": 1, "own_weight": 0, "bias": 0}

    def __init__(self, n_groups: int, shared_dim: int, own_dim: int, out_features: int):
        super().__init__()
        fan_in = shared_dim + own_dim
        self.n_groups, self.in_features, self.out_features = n_groups, fan_in, out_features
        # A part of size 0 has no weight (the parameter is None).
        self.shared_weight = nn.Parameter(th.empty(shared_dim, n_groups, out_features)) if shared_dim else None
        self.own_weight = nn.Parameter(th.empty(n_groups, own_dim, out_features)) if own_dim else None
        self.bias = nn.Parameter(th.empty(n_groups, 1, out_features))
        for param in (self.shared_weight, self.own_weight, self.bias):
            if param is not None:
                uniform_fan_in_(param, fan_in)

    def shared(self, x: th.Tensor) -> th.Tensor:
        """
        :param x: (batch, shared_dim), the same for all agents
        :return: (n_groups, batch, out) without the bias
        """
        assert self.shared_weight is not None, "shared() needs a shared input part (shared_dim > 0)"
        batch = x.shape[0]
        out = x @ self.shared_weight.view(x.shape[1], -1)  # (batch, n_groups * out)
        return out.view(batch, self.n_groups, self.out_features).transpose(0, 1)

    def forward(self, shared: th.Tensor | None, own: th.Tensor | None, repeat: int = 1, n: int | None = None) -> th.Tensor:
        """
        :param shared: (batch, shared_dim) or None when ``shared_dim`` is 0
        :param own: (n_groups, repeat * batch, own_dim), or (n, ...), or None when ``own_dim`` is 0
        :param repeat: how many rows of ``own`` (agents stacked along the batch) each shared row serves
        :param n: apply the first ``n`` groups' weights only (None: all)
        :return: (n_groups or n, repeat * batch, out)
        """
        bias = self.bias if n is None else self.bias[:n]
        own_weight = self.own_weight if n is None or self.own_weight is None else self.own_weight[:n]
        if shared is None:
            assert own is not None and own_weight is not None, "an input needs a shared or an own part"
            return th.baddbmm(bias, own, own_weight)
        out = (self.shared(shared) if n is None else self.shared(shared)[:n]) + bias
        if repeat > 1:
            out = out.repeat(1, repeat, 1)
        if own is None:
            return out
        assert own_weight is not None, "an own input part needs own_dim > 0"
        return th.baddbmm(out, own, own_weight)


class AgentLayerNorm(nn.Module):
    """
    LayerNorm over the last dimension with an affine transform per agent.

    :param n_groups: number of agents
    :param dim: normalised size
    """

    group_dims: ClassVar[dict[str, int]] = {"weight": 0, "bias": 0}

    def __init__(self, n_groups: int, dim: int):
        super().__init__()
        self.weight = nn.Parameter(th.ones(n_groups, 1, dim))
        self.bias = nn.Parameter(th.zeros(n_groups, 1, dim))

    def forward(self, x: th.Tensor) -> th.Tensor:
        """:param x: (n_groups, batch, dim)"""
        return th.addcmul(self.bias, nn.functional.layer_norm(x, x.shape[-1:]), self.weight)
