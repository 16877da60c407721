"""
The LSTM actor (the paper's MADDPG-LSTMactor): the agent-batched LSTM, each step's gates computed at that step, in
place, and the window's backward by hand.
"""

from collections.abc import Sequence
from typing import Any, ClassVar

import torch as th
from torch import nn
from torch.autograd.function import once_differentiable

from sb3_marl.common.sequence.base import SequencePolicy
from sb3_marl.common.torch_layers import AgentLinear, compute_dtype, uniform_fan_in_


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
        dtype = compute_dtype(x)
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
    :param hidden_size: LSTM hidden size, the features the actor's head reads
    """

    group_dims: ClassVar[dict[str, int]] = {"hidden_gates": 0}

    def __init__(self, n_groups: int, input_dim: int, hidden_size: int):
        super().__init__()
        self.hidden_size = self.features_dim = hidden_size
        self.input_gates = AgentLinear(n_groups, input_dim, 4 * hidden_size)
        self.hidden_gates = nn.Parameter(th.empty(n_groups, hidden_size, 4 * hidden_size))
        for param in (self.input_gates.weight, self.input_gates.bias, self.hidden_gates):
            uniform_fan_in_(param, hidden_size)  # nn.LSTM's initialisation
        #: the recurrence backpropagates by hand (False: through autograd step by step, the reference; the same values
        #: up to the order of the weight gradients' sums)
        self.hand_backward = True
        self.register_load_state_dict_pre_hook(_unnest_legacy_keys)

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
        weight = self.hidden_gates.to(compute_dtype(x))  # cast once under autocast, as in-place products are not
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


def _unnest_legacy_keys(module: nn.Module, state_dict: dict[str, Any], prefix: str, *args: Any) -> None:
    """
    Read the parameters of models saved before the LSTM was the actor's extractor itself, when it sat in a wrapper
    as its ``lstm`` (``actor.extractor.lstm.hidden_gates``, now ``actor.extractor.hidden_gates``).
    """
    for key in [key for key in state_dict if key.startswith(prefix + "lstm.")]:
        state_dict[prefix + key[len(prefix) + len("lstm.") :]] = state_dict.pop(key)


class LstmPolicy(SequencePolicy):
    """
    LSTM actors over the window (MADDPG-LSTMactor).

    :param seq_len: window length (set by the algorithm's ``seq_len``)
    :param hidden_size: LSTM hidden size
    """

    kind = "lstm"
    # bfloat16 pays for the LSTM actor's update at a 20-step window, not at 5 or 50 (docs/benchmarks.md, ``precision="bf16"``)
    bf16_min_seq_len = 20

    def __init__(self, *args: Any, seq_len: int = 5, hidden_size: int = 64, **kwargs: Any):
        super().__init__(*args, seq_len=seq_len, extractor_kwargs={"hidden_size": hidden_size}, **kwargs)

    def make_extractor(self, n_groups: int, input_dim: int, **extractor_kwargs: Any) -> nn.Module:
        return AgentLSTM(n_groups, input_dim, extractor_kwargs["hidden_size"])
