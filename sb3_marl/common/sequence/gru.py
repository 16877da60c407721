"""
The GRU actor: a GRU per agent over the window, all agents in one call per time step, as the LSTM's
(:class:`~sb3_marl.common.sequence.lstm.AgentLSTM`). GRU is the recurrent cell of FACMAC's and EPyMARL's agents.
Not in the paper: this project's fourth sequence actor, registered in :mod:`sb3_marl.common.sequence`.
"""

from typing import Any, ClassVar

import torch as th
from torch import nn

from sb3_marl.common.sequence.base import SequencePolicy
from sb3_marl.common.torch_layers import AgentLinear, compute_dtype, uniform_fan_in_


class AgentGRU(nn.Module):
    """
    A GRU per agent over a window (``torch.nn.GRU``'s equations, gates in the order reset, update, new), read at the
    last step. The masked positions of a window must be a prefix (as the sequence buffer and the rolling prediction
    window make them): the state stays zero through them, as if they were skipped.

    :param n_groups: number of agents (or groups of agents sharing one GRU)
    :param input_dim: input size
    :param hidden_size: hidden size, the features the actor's head reads
    """

    group_dims: ClassVar[dict[str, int]] = {"hidden_gates": 0, "hidden_bias": 0}

    def __init__(self, n_groups: int, input_dim: int, hidden_size: int):
        super().__init__()
        self.hidden_size = self.features_dim = hidden_size
        self.input_gates = AgentLinear(n_groups, input_dim, 3 * hidden_size)
        self.hidden_gates = nn.Parameter(th.empty(n_groups, hidden_size, 3 * hidden_size))
        # the hidden side's bias stays apart: the new gate scales it by the reset gate
        self.hidden_bias = nn.Parameter(th.empty(n_groups, 1, 3 * hidden_size))
        for param in (self.input_gates.weight, self.input_gates.bias, self.hidden_gates, self.hidden_bias):
            uniform_fan_in_(param, hidden_size)  # nn.GRU's initialisation

    def forward(self, x: th.Tensor, mask: th.Tensor) -> th.Tensor:
        """
        :param x: (n_groups, batch, seq_len, input_dim)
        :param mask: (batch, seq_len), True on real steps
        :return: the last hidden state, (n_groups, batch, hidden_size)
        """
        groups, batch, seq_len, _ = x.shape
        keep = mask.to(x.dtype).t().reshape(seq_len, 1, batch, 1)
        dtype = compute_dtype(x)
        weight, bias = self.hidden_gates.to(dtype), self.hidden_bias.to(dtype)  # cast once under autocast
        size = self.hidden_size
        h = x.new_zeros(groups, batch, size)
        for t, step in enumerate(x.unbind(dim=2)):
            inputs = self.input_gates(step)  # (groups, batch, 3 * hidden)
            hidden = th.baddbmm(bias, h.to(dtype), weight)
            reset, update = th.sigmoid(inputs[..., : 2 * size] + hidden[..., : 2 * size]).chunk(2, dim=-1)
            new = th.tanh(inputs[..., 2 * size :] + reset * hidden[..., 2 * size :])
            h = ((1.0 - update) * new + update * h) * keep[t]
        return h


class GruPolicy(SequencePolicy):
    """
    GRU actors over the window (this project's; FACMAC's and EPyMARL's recurrent agents use a GRU cell).

    :param seq_len: window length (set by the algorithm's ``seq_len``)
    :param hidden_size: GRU hidden size
    """

    kind = "gru"

    def __init__(self, *args: Any, seq_len: int = 5, hidden_size: int = 64, **kwargs: Any):
        super().__init__(*args, seq_len=seq_len, extractor_kwargs={"hidden_size": hidden_size}, **kwargs)

    def make_extractor(self, n_groups: int, input_dim: int, **extractor_kwargs: Any) -> nn.Module:
        return AgentGRU(n_groups, input_dim, extractor_kwargs["hidden_size"])
