"""
The self-attention and Transformer actors (the paper's MADDPG-ATTENTIONactor and MADDPG-TRANSactor): agent-batched
attention blocks over the window, the last block computing the current step's output only.
"""

import math
from typing import Any, cast

import torch as th
from torch import nn

from sb3_marl.common.sequence.base import SequencePolicy
from sb3_marl.common.torch_layers import AgentLayerNorm, AgentLinear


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


class AgentAttentionExtractor(nn.Module):
    """
    Each agent's window embedded, coded by position and passed through attention blocks, read at the last (current)
    position.

    :param n_groups: number of agents
    :param input_dim: observation size
    :param seq_len: window length
    :param hidden_size: attention width
    :param n_heads: attention heads
    :param ff_dim: feed-forward width of each block (None: attention only)
    :param dropout: attention and feed-forward dropout
    :param n_blocks: attention blocks
    """

    def __init__(
        self,
        n_groups: int,
        input_dim: int,
        seq_len: int,
        hidden_size: int,
        n_heads: int,
        ff_dim: int | None,
        dropout: float,
        n_blocks: int = 1,
    ):
        super().__init__()
        self.features_dim = hidden_size
        #: the last attention block computes the last position's output only, folding its key and value projections
        #: (and, for a single block, the embedding) into the query and the weights (False: every position's, the
        #: reference)
        self.last_query_only = True
        self.embed = AgentLinear(n_groups, input_dim, hidden_size)
        self.register_buffer("positions", sinusoidal_positions(seq_len, hidden_size), persistent=False)
        self.blocks = nn.ModuleList(
            AgentAttentionBlock(n_groups, hidden_size, n_heads, ff_dim, dropout) for _ in range(n_blocks)
        )

    def forward(self, windows: th.Tensor, mask: th.Tensor) -> th.Tensor:
        """
        :param windows: (n_groups, batch, seq_len, input_dim), zeros at masked positions
        :param mask: (batch, seq_len), True on real steps; the last position is always real
        :return: (n_groups, batch, features_dim)
        """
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


class AttentionPolicy(SequencePolicy):
    """
    One self-attention layer with residual and LayerNorm over the window (MADDPG-ATTENTIONactor).

    :param seq_len: window length (set by the algorithm's ``seq_len``)
    :param hidden_size: attention width
    :param n_heads: attention heads (the paper: 4)
    :param dropout: attention dropout (the paper: 0.1); off in target networks and at prediction
    """

    kind = "attention"

    def __init__(
        self, *args: Any, seq_len: int = 5, hidden_size: int = 64, n_heads: int = 4, dropout: float = 0.1, **kwargs: Any
    ):
        extractor_kwargs = {"hidden_size": hidden_size, "n_heads": n_heads, "dropout": dropout}
        super().__init__(*args, seq_len=seq_len, extractor_kwargs=extractor_kwargs, **kwargs)

    def make_extractor(self, n_groups: int, input_dim: int, **extractor_kwargs: Any) -> nn.Module:
        return AgentAttentionExtractor(n_groups, input_dim, self.seq_len, ff_dim=None, **extractor_kwargs)


class TransformerPolicy(SequencePolicy):
    """
    Transformer encoder actors over the window (MADDPG-TRANSactor).

    :param seq_len: window length (set by the algorithm's ``seq_len``)
    :param hidden_size: model width
    :param n_heads: attention heads (the paper: 4)
    :param ff_dim: feed-forward width (the paper: 256)
    :param dropout: attention and feed-forward dropout (the paper: 0.1); off in target networks and at prediction
    :param n_layers: encoder layers
    """

    kind = "transformer"

    def __init__(
        self,
        *args: Any,
        seq_len: int = 5,
        hidden_size: int = 64,
        n_heads: int = 4,
        ff_dim: int = 256,
        dropout: float = 0.1,
        n_layers: int = 1,
        **kwargs: Any,
    ):
        extractor_kwargs = {"hidden_size": hidden_size, "n_heads": n_heads, "ff_dim": ff_dim, "dropout": dropout}
        super().__init__(*args, seq_len=seq_len, extractor_kwargs={**extractor_kwargs, "n_layers": n_layers}, **kwargs)

    def make_extractor(self, n_groups: int, input_dim: int, **extractor_kwargs: Any) -> nn.Module:
        settings = dict(extractor_kwargs)
        return AgentAttentionExtractor(n_groups, input_dim, self.seq_len, n_blocks=settings.pop("n_layers"), **settings)
