"""Agent-batched layers: one module holds the weights of every agent, applied with batched matmuls."""

import itertools
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import ClassVar, cast

import torch as th
from torch import nn
from torch.autograd.function import once_differentiable


def _uniform_fan_in_(tensor: th.Tensor, fan_in: int) -> None:
    # nn.Linear's default initialisation, U(-1/sqrt(fan_in), 1/sqrt(fan_in)), for each agent separately.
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


#: the settings of ``share_parameters``: which networks the agents of a group share
SHARE_PARAMETERS = ("none", "actors", "critics", "all")


def default_group(agent: str) -> str:
    """An agent's group by name: the prefix before a last ``_<number>`` (``adversary_0`` -> ``adversary``), else the name."""
    match = re.fullmatch(r"(.+)_\d+", agent)
    return match.group(1) if match else agent


@dataclass(frozen=True)
class AgentGroups:
    """
    Which agents share one network: ``group_of[a]`` is agent a's group, ``position[a]`` its place in the group
    (groups in order of their first agent, agents in their env order).

    :param names: the groups' names
    :param group_of: each agent's group index
    :param position: each agent's index within its group
    """

    names: tuple[str, ...]
    group_of: tuple[int, ...]
    position: tuple[int, ...]

    @classmethod
    def from_agents(cls, agents: Sequence[str], agent_groups: Mapping[str, Sequence[str]] | None = None) -> "AgentGroups":
        """
        :param agents: the agents' names, in env order
        :param agent_groups: ``{group: [agent, ...]}`` covering every agent once; None: by name (:func:`default_group`)
        :return: the groups
        """
        if agent_groups is None:
            key = {agent: default_group(agent) for agent in agents}
        else:
            key = {agent: group for group, members in agent_groups.items() for agent in members}
            listed = [agent for members in agent_groups.values() for agent in members]
            unknown = sorted(set(listed) - set(agents))
            repeated = sorted({agent for agent in listed if listed.count(agent) > 1})
            missing = [agent for agent in agents if agent not in key]
            if unknown or repeated or missing:
                raise ValueError(
                    f"agent_groups must name every agent of {list(agents)} exactly once: unknown {unknown}, listed more "
                    f"than once {repeated}, missing {missing}."
                )
        names = tuple(dict.fromkeys(key[agent] for agent in agents))
        group_of = tuple(names.index(key[agent]) for agent in agents)
        position = tuple(group_of[:a].count(group_of[a]) for a in range(len(agents)))
        return cls(names, group_of, position)

    @classmethod
    def separate(cls, n_agents: int) -> "AgentGroups":
        """Every agent its own network (no sharing)."""
        return cls(tuple(str(a) for a in range(n_agents)), tuple(range(n_agents)), (0,) * n_agents)

    @property
    def n_groups(self) -> int:
        return len(self.names)

    @property
    def size(self) -> int:
        """The largest group's number of agents (smaller groups are padded to it when stacked)."""
        return max(self.position) + 1

    @property
    def shared(self) -> bool:
        """Whether some agents share a network."""
        return self.size > 1


class AgentGrouping(nn.Module):
    """
    Stacks the agents of each group along the batch, so that a group's shared network is one matrix product:
    ``(replicas * n_agents, batch, ...) -> (replicas * n_groups, size * batch, ...)`` and back (``replicas``: the
    critics per agent, each with its own weights). Without sharing both are the identity; with groups that are
    contiguous runs of one size, views; otherwise one gather each, smaller groups padded with zero rows.

    :param groups: the groups
    :param replicas: how many networks each agent has (``n_critics``)
    :param agent_id: append each agent's one-hot position in its group to the inputs (:meth:`with_id`)
    """

    gather_index: th.Tensor
    scatter_index: th.Tensor
    ids: th.Tensor

    def __init__(self, groups: AgentGroups, replicas: int = 1, agent_id: bool = False):
        super().__init__()
        self.groups, self.replicas = groups, replicas
        self.n_agents, self.size = len(groups.group_of), groups.size
        self.id_dim = self.size if agent_id else 0
        n_groups, size = groups.n_groups, self.size
        slots = [groups.group_of[a] * size + groups.position[a] for a in range(self.n_agents)]
        self.identity = not groups.shared
        self.view_only = slots == list(range(self.n_agents)) and n_groups * size == self.n_agents
        # slot (r, g, p) <- row (r, a) of the input; padding slots read the zero row appended at the end
        gather = th.full((replicas, n_groups * size), replicas * self.n_agents, dtype=th.long)
        scatter = th.empty(replicas, self.n_agents, dtype=th.long)
        for r in range(replicas):
            for a, slot in enumerate(slots):
                gather[r, slot] = r * self.n_agents + a
                scatter[r, a] = r * n_groups * size + slot
        self.register_buffer("gather_index", gather.view(-1), persistent=False)
        self.register_buffer("scatter_index", scatter.view(-1), persistent=False)
        ids = th.zeros(self.n_agents, 1, self.id_dim)
        if agent_id:
            ids[th.arange(self.n_agents), 0, th.as_tensor(groups.position)] = 1.0
        self.register_buffer("ids", ids, persistent=False)

    def with_id(self, x: th.Tensor) -> th.Tensor:
        """
        :param x: (m * n_agents, batch, ..., features), agent-major within each of the m blocks
        :return: (m * n_agents, batch, ..., features + id_dim), each agent's one-hot position appended (if ``agent_id``)
        """
        if not self.id_dim:
            return x
        ids = self.ids.repeat(x.shape[0] // self.n_agents, 1, 1)
        ids = ids.view(x.shape[0], 1, *([1] * (x.dim() - 3)), self.id_dim).expand(*x.shape[:-1], self.id_dim)
        return th.cat([x, ids], dim=-1)

    def stack(self, x: th.Tensor) -> th.Tensor:
        """:param x: (replicas * n_agents, batch, ...); :return: (replicas * n_groups, size * batch, ...)"""
        if self.identity:
            return x
        rows, batch, rest = x.shape[0], x.shape[1], x.shape[2:]
        n_groups = self.groups.n_groups
        if self.view_only:
            return x.reshape(rows // self.size, self.size * batch, *rest)
        padded = th.cat([x, x.new_zeros(1, batch, *rest)])
        return padded[self.gather_index].view(self.replicas * n_groups, self.size * batch, *rest)

    def unstack(self, y: th.Tensor) -> th.Tensor:
        """:param y: (replicas * n_groups, size * batch, ...); :return: (replicas * n_agents, batch, ...)"""
        if self.identity:
            return y
        batch = y.shape[1] // self.size
        rest = y.shape[2:]
        slots = y.reshape(y.shape[0] * self.size, batch, *rest)
        return slots if self.view_only else slots[self.scatter_index]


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

    def forward(self, x: th.Tensor) -> th.Tensor:
        for layer in self.layers[:-1]:
            x = self.activation(layer(x))
        return full_precision(self.layers[-1], x)  # fp32 values under bf16 autocast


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
                _uniform_fan_in_(param, fan_in)

    def shared(self, x: th.Tensor) -> th.Tensor:
        """
        :param x: (batch, shared_dim), the same for all agents
        :return: (n_groups, batch, out) without the bias
        """
        assert self.shared_weight is not None, "shared() needs a shared input part (shared_dim > 0)"
        batch = x.shape[0]
        out = x @ self.shared_weight.view(x.shape[1], -1)  # (batch, n_groups * out)
        return out.view(batch, self.n_groups, self.out_features).transpose(0, 1)

    def forward(self, shared: th.Tensor | None, own: th.Tensor | None, repeat: int = 1) -> th.Tensor:
        """
        :param shared: (batch, shared_dim) or None when ``shared_dim`` is 0
        :param own: (n_groups, repeat * batch, own_dim) or None when ``own_dim`` is 0
        :param repeat: how many rows of ``own`` (agents stacked along the batch) each shared row serves
        :return: (n_groups, repeat * batch, out)
        """
        if shared is None:
            assert own is not None and self.own_weight is not None, "an input needs a shared or an own part"
            return th.baddbmm(self.bias, own, self.own_weight)
        out = self.shared(shared) + self.bias
        if repeat > 1:
            out = out.repeat(1, repeat, 1)
        if own is None:
            return out
        assert self.own_weight is not None, "an own input part needs own_dim > 0"
        return th.baddbmm(out, own, self.own_weight)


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


def sinusoidal_positions(seq_len: int, dim: int) -> th.Tensor:
    """
    Sinusoidal position codes, (seq_len, dim), for windows whose last position is the current step: position k
    gets the code of its distance to the current step, so the current step is coded alike at any episode time.
    """
    distance = th.arange(seq_len - 1, -1, -1, dtype=th.float32).unsqueeze(1)
    freqs = th.exp(th.arange(0, dim, 2, dtype=th.float32) * (-math.log(10_000.0) / dim))
    codes = th.zeros(seq_len, dim)
    codes[:, 0::2] = th.sin(distance * freqs)
    codes[:, 1::2] = th.cos(distance * freqs)[:, : dim // 2]
    return codes


def _lstm_cell(gates: th.Tensor, c: th.Tensor, keep: th.Tensor) -> tuple[th.Tensor, th.Tensor, tuple[th.Tensor, ...]]:
    """
    The element-wise half of an LSTM step, gates in the order input, forget, output, cell.

    :param gates: (..., 4 * hidden) pre-activations
    :param c: the previous cell state
    :param keep: 1 on real steps, 0 on masked ones (the masked positions of a window are a prefix, before the
        episode start or the buffer's write boundary: zeroing the state there is the same as skipping them)
    :return: the hidden and cell states, and what the backward reads (the three sigmoids, the cell candidate,
        ``tanh`` of the new cell state)
    """
    hidden = gates.shape[-1] // 4
    sig = th.sigmoid(gates[..., : 3 * hidden])
    g = th.tanh(gates[..., 3 * hidden :])
    c = (sig[..., hidden : 2 * hidden] * c + sig[..., :hidden] * g) * keep
    tanh_c = th.tanh(c)
    return sig[..., 2 * hidden :] * tanh_c, c, (sig, g, tanh_c)


def _lstm_cell_backward(
    grad_h: th.Tensor, grad_c: th.Tensor | None, saved: Sequence[th.Tensor], keep: th.Tensor, grad_gates: th.Tensor
) -> th.Tensor:
    """
    The backward of :func:`_lstm_cell`, the operations autograd would run, writing the gates' gradient into
    ``grad_gates``.

    :param grad_h: gradient of the step's hidden state
    :param grad_c: gradient of its cell state from the next step (None at the last step)
    :param saved: what the forward saved, and the previous cell state
    :param keep: the step's mask, as in the forward
    :param grad_gates: where the gates' gradient goes, (..., 4 * hidden)
    :return: the gradient of the previous cell state
    """
    sig, g, tanh_c, c_prev = saved
    hidden = g.shape[-1]
    i, f, o = sig[..., :hidden], sig[..., hidden : 2 * hidden], sig[..., 2 * hidden :]
    th.mul(grad_h, tanh_c, out=grad_gates[..., 2 * hidden : 3 * hidden])
    grad_new = th.ops.aten.tanh_backward(grad_h * o, tanh_c)
    if grad_c is not None:
        grad_new = grad_c + grad_new
    grad_new = grad_new * keep
    th.mul(grad_new, g, out=grad_gates[..., :hidden])
    th.mul(grad_new, c_prev, out=grad_gates[..., hidden : 2 * hidden])
    th.mul(grad_new, i, out=grad_gates[..., 3 * hidden :])
    sig_grad, g_grad = grad_gates[..., : 3 * hidden], grad_gates[..., 3 * hidden :]
    th.ops.aten.sigmoid_backward.grad_input(sig_grad, sig, grad_input=sig_grad)
    th.ops.aten.tanh_backward.grad_input(g_grad, g, grad_input=g_grad)
    return grad_new * f


def _compute_dtype(x: th.Tensor) -> th.dtype:
    """The dtype autocast computes the products in (``x``'s own outside autocast)."""
    device = x.device.type
    return th.get_autocast_dtype(device) if th.is_autocast_enabled(device) else x.dtype


class _LstmLayer(th.autograd.Function):
    """
    :class:`AgentLSTM` over a window, with a hand-written backward: the gates' gradient of every step goes into one
    tensor (autograd zero-fills and copies a full-size gradient for each of the five slices of the gates, then stacks
    the steps), and the weights get their gradients from one product over all steps each instead of one per step.
    Each step's input half of the gates is computed at that step and the hidden half added into it in place, so no
    window-sized gate tensor is written, nor copied at each step. The element-wise operations are autograd's, so the
    values are the same up to the order of the weight gradients' sums.

    Inputs: the window, time-major ``(n_groups, seq_len, batch, input_dim)``; the input-to-gates weights and bias; the
    hidden-to-gates weights; the masks ``(seq_len, 1, batch, 1)``. Output: the last hidden state.
    """

    @staticmethod
    def forward(
        ctx, x: th.Tensor, input_weight: th.Tensor, input_bias: th.Tensor, hidden_gates: th.Tensor, keep: th.Tensor
    ) -> th.Tensor:
        groups, seq_len, batch, _ = x.shape
        # the products in autocast's dtype, cast once (a no-op in fp32)
        dtype = _compute_dtype(x)
        x, input_weight, input_bias, weight = (t.to(dtype) for t in (x, input_weight, input_bias, hidden_gates))
        c = keep.new_zeros(groups, batch, hidden_gates.shape[1])
        hs: list[th.Tensor] = []
        saved: list[th.Tensor] = []
        for t in range(seq_len):
            gates = th.baddbmm(input_bias, x[:, t], input_weight)
            if t > 0:  # the first step's hidden state is zero
                gates.baddbmm_(hs[-1].to(dtype), weight)
            h, c_new, cell = _lstm_cell(gates, c, keep[t])
            hs.append(h)
            saved += [*cell, c]
            c = c_new
        ctx.save_for_backward(x, input_weight, weight, keep, *hs[:-1], *saved)
        return h

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_h: th.Tensor) -> tuple[th.Tensor | None, ...]:
        x, input_weight, weight, keep, *tensors = ctx.saved_tensors
        seq_len = keep.shape[0]
        hs, saved = tensors[: seq_len - 1], tensors[seq_len - 1 :]
        groups, batch, hidden = grad_h.shape
        grad_gates = saved[0].new_empty(groups, seq_len, batch, 4 * hidden)
        weight_t = weight.transpose(1, 2)
        grad_c = None
        for t in reversed(range(seq_len)):
            grad_c = _lstm_cell_backward(grad_h, grad_c, saved[4 * t : 4 * t + 4], keep[t], grad_gates[:, t])
            if t > 0:
                grad_h = th.bmm(grad_gates[:, t], weight_t)
        every = grad_gates.view(groups, seq_len * batch, 4 * hidden)
        grad_x = th.bmm(every, input_weight.transpose(1, 2)).view_as(x) if ctx.needs_input_grad[0] else None
        grad_input_weight = th.bmm(x.view(groups, seq_len * batch, -1).transpose(1, 2), every)
        grad_weight = None  # also with one step: no hidden state reached the gates (autograd's None)
        if ctx.needs_input_grad[3] and seq_len > 1:
            h_prev = th.stack(hs, dim=1).view(groups, (seq_len - 1) * batch, hidden).to(weight.dtype)
            later = grad_gates[:, 1:].reshape(groups, (seq_len - 1) * batch, 4 * hidden)
            grad_weight = th.bmm(h_prev.transpose(1, 2), later)
        return grad_x, grad_input_weight, every.sum(1, keepdim=True), grad_weight, None


class AgentLSTM(nn.Module):
    """
    An LSTM per agent over a window, all agents in one call per time step (windows are short: the loop is
    over time, never over agents). The masked positions of a window must be a prefix (as the sequence buffer and
    the rolling prediction window make them): the state stays zero through them, as if they were skipped.

    :param n_groups: number of agents
    :param input_dim: input size
    :param hidden_size: LSTM hidden size
    """

    group_dims: ClassVar[dict[str, int]] = {"hidden_gates": 0}

    def __init__(self, n_groups: int, input_dim: int, hidden_size: int):
        super().__init__()
        self.hidden_size = hidden_size
        self.input_gates = AgentLinear(n_groups, input_dim, 4 * hidden_size)
        self.hidden_gates = nn.Parameter(th.empty(n_groups, hidden_size, 4 * hidden_size))
        for param in (self.input_gates.weight, self.input_gates.bias, self.hidden_gates):
            _uniform_fan_in_(param, hidden_size)  # nn.LSTM's initialisation
        #: the recurrence backpropagates by hand (False: through autograd step by step, the reference; the same values
        #: up to the order of the weight gradients' sums)
        self.hand_backward = True

    def forward(self, x: th.Tensor, mask: th.Tensor) -> th.Tensor:
        """
        :param x: (n_groups, batch, seq_len, input_dim)
        :param mask: (batch, seq_len), True on real steps
        :return: the last hidden state, (n_groups, batch, hidden_size)
        """
        groups, batch, seq_len, _ = x.shape
        keep = mask.to(x.dtype).t().reshape(seq_len, 1, batch, 1)
        linear = self.input_gates
        if self.hand_backward and th.is_grad_enabled():
            # time-major: each step's input, and the gates' gradient, are contiguous (without gradients, the loop
            # below: it keeps no step's tensors)
            return _LstmLayer.apply(x.transpose(1, 2).contiguous(), linear.weight, linear.bias, self.hidden_gates, keep)
        weight = self.hidden_gates.to(_compute_dtype(x))  # cast once under autocast, as in-place products are not
        h = x.new_zeros(groups, batch, self.hidden_size)
        c = x.new_zeros(groups, batch, self.hidden_size)
        # each step's input half when it is needed: no window-sized gate tensor (unbind, not x[:, :, t]: each
        # indexing's backward would allocate and zero-fill all of x)
        for t, step in enumerate(x.unbind(dim=2)):
            gates = linear(step)
            if t > 0:  # the first step's hidden state is zero
                gates.baddbmm_(h.to(weight.dtype), weight)
            h, c, _ = _lstm_cell(gates, c, keep[t])
        return h


class AgentAttentionBlock(nn.Module):
    """
    One (post-norm) self-attention block per agent: multi-head attention with residual and LayerNorm, then
    optionally a feed-forward sub-layer with residual and LayerNorm (a Transformer encoder layer). Masked
    positions are never attended to.

    :param n_groups: number of agents
    :param d_model: model width
    :param n_heads: attention heads
    :param ff_dim: feed-forward width (None: attention only)
    :param dropout: dropout probability (active in training mode only)
    """

    @property
    def reads_training_mode(self) -> bool:
        """Dropout makes training and evaluation differ (see :func:`sb3_marl.common.utils.reads_training_mode`)."""
        return self.dropout > 0

    def __init__(self, n_groups: int, d_model: int, n_heads: int, ff_dim: int | None, dropout: float):
        super().__init__()
        if d_model % n_heads != 0:
            raise ValueError(f"The attention width {d_model} must be a multiple of the number of heads {n_heads}.")
        self.n_heads, self.dropout = n_heads, dropout
        # Separate projections: their outputs are contiguous, so splitting heads is a view and the backward needs no
        # concatenation (slicing one stacked projection cost a copy forward and a concatenation backward).
        self.query, self.key, self.value = (AgentLinear(n_groups, d_model, d_model) for _ in range(3))
        self.out = AgentLinear(n_groups, d_model, d_model)
        self.norm1 = AgentLayerNorm(n_groups, d_model)
        self.ff = (
            nn.ModuleList([AgentLinear(n_groups, d_model, ff_dim), AgentLinear(n_groups, ff_dim, d_model)]) if ff_dim else None
        )
        self.norm2 = AgentLayerNorm(n_groups, d_model) if ff_dim else None

    def _drop(self, x: th.Tensor) -> th.Tensor:
        return nn.functional.dropout(x, self.dropout, self.training)

    def _feed_forward(self, x: th.Tensor) -> th.Tensor:
        if self.ff is None or self.norm2 is None:
            return x
        return self.norm2(x + self._drop(self.ff[1](self._drop(th.relu(self.ff[0](x))))))

    def forward(self, x: th.Tensor, mask: th.Tensor, last_only: bool = False) -> th.Tensor:
        """
        :param x: (n_groups, batch * seq_len, d_model)
        :param mask: (batch, seq_len), True on real steps
        :param last_only: compute the output at the last position only (every position is still attended to):
            what the actor reads of its last block (:meth:`forward_last`)
        :return: same shape as ``x``; (n_groups, batch, d_model) with ``last_only``
        """
        groups, batch, seq_len = x.shape[0], mask.shape[0], mask.shape[1]
        d_model, heads = x.shape[-1], self.n_heads
        if last_only:
            tokens = x.view(groups, batch, seq_len, d_model)
            return self.forward_last(tokens[:, :, -1], mask, tokens)

        def split_heads(t: th.Tensor) -> th.Tensor:
            return t.view(groups * batch, seq_len, heads, d_model // heads).transpose(1, 2)

        q, k, v = (split_heads(proj(x)) for proj in (self.query, self.key, self.value))
        attn_mask = mask.repeat(groups, 1).view(groups * batch, 1, 1, seq_len)  # keys that may be attended to
        y = nn.functional.scaled_dot_product_attention(
            q, k, v, attn_mask=attn_mask, dropout_p=self.dropout if self.training else 0.0
        )
        y = y.transpose(1, 2).reshape(groups, batch * seq_len, d_model)
        return self._feed_forward(self.norm1(x + self._drop(self.out(y))))

    def forward_last(
        self,
        queries: th.Tensor,
        mask: th.Tensor,
        tokens: th.Tensor,
        embedding: tuple[AgentLinear, th.Tensor] | None = None,
    ) -> th.Tensor:
        """
        The block's output at the last position only, its query attending to every position, with the key and value
        projections folded into the query and the attention weights, so no position but the last is projected.

        A head's score of position ``l`` is ``q . (W_k x_l + b_k) = (W_k^T q) . x_l + q . b_k``; ``q . b_k`` is
        the same at every position, so the softmax cancels it (``b_k``'s gradient is exactly zero, as in exact
        arithmetic). Its output is ``sum_l p_l (W_v x_l + b_v) = W_v (sum_l p_l x_l) + b_v sum_l p_l``. Where the
        block's input is an embedding, ``x_l = W_e u_l + b_e + pos_l`` (the first block of an actor), the fold goes
        through it too: the scores are ``(W_e^T W_k^T q) . u_l + (W_k^T q) . pos_l`` and the mix is
        ``W_e (sum_l p_l u_l) + b_e sum_l p_l + sum_l p_l pos_l``, so nothing of the size of the window times
        ``d_model`` is computed at all. The same values as the every-position path up to float rounding, for
        about ``2 d^2 + 2 heads L (k + d)`` multiply-adds per sample instead of ``(2 L + 4) d^2 + 2 L d``.

        :param queries: the block's input at the last position, (n_groups, batch, d_model)
        :param mask: (batch, seq_len), True on real steps
        :param tokens: the window, (n_groups, batch, seq_len, k): the block's input at every position itself
            (k = d_model), or what ``embedding`` embeds
        :param embedding: where the block's input comes from, the embedding layer and the position codes added
            after it, (seq_len, d_model) (None: ``tokens`` is the input)
        :return: (n_groups, batch, d_model)
        """
        groups, batch, seq_len, width = tokens.shape
        d_model, heads = queries.shape[-1], self.n_heads
        head_dim = d_model // heads
        q = self.query(queries).view(groups, batch, heads, head_dim) / math.sqrt(head_dim)
        # W_k^T q, made contiguous (groups, batch * heads, d_model) so the products below need no copies
        folded = th.einsum("gbhj,gihj->gbhi", q, self.key.weight.view(groups, d_model, heads, head_dim))
        folded = folded.reshape(groups, batch * heads, d_model)
        token_query = folded if embedding is None else th.bmm(folded, embedding[0].weight.transpose(1, 2))
        scores = th.matmul(token_query.view(groups, batch, heads, width), tokens.transpose(2, 3))
        if embedding is not None:
            scores = scores + th.matmul(folded, embedding[1].t()).view(groups, batch, heads, seq_len)
        scores = scores.masked_fill(~mask.view(1, batch, 1, seq_len), float("-inf"))
        weights = self._drop(th.softmax(scores, dim=-1))
        mixed = th.matmul(weights, tokens).view(groups, batch * heads, width)  # sum_l p_l u_l
        if embedding is not None:
            embed, positions = embedding
            # sum_l p_l (b_e + pos_l) holds b_e sum_l p_l, which is b_e but under dropout
            offsets = th.bmm(weights.view(groups, batch * heads, seq_len), embed.bias + positions)
            mixed = th.baddbmm(offsets, mixed, embed.weight)
        value_weight = self.value.weight.view(groups, d_model, heads, head_dim)
        y = th.einsum("gbhi,gihj->gbhj", mixed.view(groups, batch, heads, d_model), value_weight)
        value_bias = self.value.bias.view(groups, 1, heads, head_dim)
        if self.training and self.dropout > 0:  # the weights sum to 1, but not under dropout
            value_bias = value_bias * weights.sum(-1, keepdim=True)
        y = (y + value_bias).reshape(groups, batch, d_model)
        return self._feed_forward(self.norm1(queries + self._drop(self.out(y))))


class AgentSequenceExtractor(nn.Module):
    """
    Features of each agent's window of observations, read at the last (current) position.

    :param n_groups: number of agents
    :param input_dim: observation size
    :param seq_len: window length
    :param kind: ``"lstm"``, ``"attention"`` (one self-attention layer) or ``"transformer"`` (encoder layers)
    :param hidden_size: LSTM hidden size / attention width
    :param n_heads: attention heads
    :param ff_dim: Transformer feed-forward width
    :param dropout: attention and feed-forward dropout
    :param n_layers: Transformer encoder layers
    """

    def __init__(
        self,
        n_groups: int,
        input_dim: int,
        seq_len: int,
        kind: str,
        hidden_size: int = 64,
        n_heads: int = 4,
        ff_dim: int = 256,
        dropout: float = 0.1,
        n_layers: int = 1,
    ):
        super().__init__()
        if kind not in ("lstm", "attention", "transformer"):
            raise ValueError(f"Unknown sequence extractor {kind!r}; expected 'lstm', 'attention' or 'transformer'.")
        self.kind, self.features_dim = kind, hidden_size
        #: the last attention block computes the last position's output only, folding its key and value projections
        #: (and, for a single block, the embedding) into the query and the weights (False: every position's, the
        #: reference)
        self.last_query_only = True
        if kind == "lstm":
            self.lstm = AgentLSTM(n_groups, input_dim, hidden_size)
            return
        self.embed = AgentLinear(n_groups, input_dim, hidden_size)
        self.register_buffer("positions", sinusoidal_positions(seq_len, hidden_size), persistent=False)
        n_blocks, block_ff = (1, None) if kind == "attention" else (n_layers, ff_dim)
        self.blocks = nn.ModuleList(
            AgentAttentionBlock(n_groups, hidden_size, n_heads, block_ff, dropout) for _ in range(n_blocks)
        )

    def forward(self, windows: th.Tensor, mask: th.Tensor) -> th.Tensor:
        """
        :param windows: (n_groups, batch, seq_len, input_dim), zeros at masked positions
        :param mask: (batch, seq_len), True on real steps; the last position is always real
        :return: (n_groups, batch, features_dim)
        """
        if self.kind == "lstm":
            return self.lstm(windows, mask)
        groups, batch, seq_len, _ = windows.shape
        if self.last_query_only and len(self.blocks) == 1:
            # the one block folds the embedding in: only the last position is embedded
            only, positions = cast(AgentAttentionBlock, self.blocks[0]), cast(th.Tensor, self.positions)
            last = self.embed(windows[:, :, -1]) + positions[-1]
            return only.forward_last(last, mask, windows, (self.embed, positions))
        x = self.embed(windows.reshape(groups, batch * seq_len, -1)).view(groups, batch, seq_len, -1) + self.positions
        x = x.view(groups, batch * seq_len, -1)
        for block in self.blocks[:-1]:
            x = block(x, mask)
        if self.last_query_only:
            return self.blocks[-1](x, mask, last_only=True)
        return self.blocks[-1](x, mask).view(groups, batch, seq_len, -1)[:, :, -1]
