"""What the actors' outputs mean: bounded continuous actions, or logits of discrete ones (Gumbel-softmax).

A discrete action of an agent is ``max_act_dim`` sub-actions (1 for ``Discrete``, ``len(nvec)`` for
``MultiDiscrete``; agents with fewer are padded), each read by the networks as a one-hot block of ``n_choices``
entries (the most choices of any sub-action; an agent's extra choices are padding, never chosen). So an actor
outputs ``(n_agents, batch, max_act_dim * n_choices)`` logits and a critic reads one-hot vectors of that width.
"""

import math

import numpy as np
import torch as th
from torch import nn

from sb3_marl.common.agent_layout import AgentLayout

#: the logit of a padded choice: never chosen, and softmax gives it a weight of exactly 0 (exp underflows)
PADDED_LOGIT = -1e9


def one_hot_actions(index: th.Tensor, n_choices: int, sub_mask: th.Tensor) -> th.Tensor:
    """
    One-hot blocks of discrete actions.

    :param index: (..., max_act_dim) the choice of each sub-action (0-based)
    :param n_choices: the block size
    :param sub_mask: broadcastable to ``index``: 1 on real sub-actions, 0 on padded ones (their block stays 0)
    :return: (..., max_act_dim * n_choices) floats
    """
    blocks = nn.functional.one_hot(index.long(), n_choices).to(sub_mask.dtype) * sub_mask.unsqueeze(-1)
    return blocks.flatten(-2)


def sample_gumbel(shape: tuple[int, ...], like: th.Tensor) -> th.Tensor:
    """Standard Gumbel noise, ``-log(-log(U))``, from torch's generator."""
    uniform = th.rand(shape, dtype=like.dtype, device=like.device)
    return -th.log((-th.log(uniform.clamp_min(1e-20))).clamp_min(1e-20))


class BoxActions(nn.Module):
    """
    The output of actors of Box actions: ``tanh`` of the last layer, in [-1, 1], with padded entries 0.

    :param layout: the agents' sizes
    """

    width_mask: th.Tensor

    def __init__(self, layout: AgentLayout):
        super().__init__()
        self.register_buffer("width_mask", th.as_tensor(layout.width_mask()).unsqueeze(1), persistent=False)

    def forward(self, x: th.Tensor) -> th.Tensor:
        """:param x: (n_agents, batch, act_dim) the last layer's output"""
        return th.tanh(x) * self.width_mask

    def saturation(self, actions: th.Tensor) -> th.Tensor:
        """
        :param actions: (n_agents, batch, act_dim) this head's output
        :return: the share of the real entries within 5% of the half-range of their bound (``|a| >= 0.95``)
        """
        saturated = (actions.abs() >= 0.95) * self.width_mask
        return saturated.sum() / (self.width_mask.sum() * actions.shape[1])


class MovementAxesActions(BoxActions):
    """
    Box actions whose first five entries are MPE's continuous movement action, ``[no-op, left, right, down, up]`` in
    [0, 1] (the env moves by ``right - left`` and ``up - down``), made from one signed value per axis: the last layer's
    output gives ``x = tanh(out[2] - out[1])`` and ``y = tanh(out[4] - out[3])``, and the action is ``[0, relu(-x),
    relu(x), relu(-y), relu(y)]``. So an actor never pushes both ways on one axis, where the two forces cancel and a
    saturated ``tanh`` passes no gradient to tell standing from moving; every movement ``tanh`` reaches is still
    reached, and the critics read the env's five entries as before. Entries after the fifth (a communication
    action) are ``tanh`` as in :class:`BoxActions`.

    :param layout: the agents' sizes: Box actions of at least five entries, the first five bounded by [0, 1]
    """

    def __init__(self, layout: AgentLayout):
        super().__init__(layout)
        low, high = layout.padded_bounds()
        wrong = [
            agent
            for a, agent in enumerate(layout.agents)
            if layout.act_dims[a] < 5 or not (np.all(low[a, :5] == 0.0) and np.all(high[a, :5] == 1.0))
        ]
        if layout.discrete or wrong:
            raise ValueError(
                "movement_axes is for MPE's continuous movement actions, Box actions whose first five entries are "
                f"bounded by [0, 1]; {'the actions are discrete' if layout.discrete else f'the agents {wrong} have others'} "
                f"({layout.describe()})."
            )

    def forward(self, x: th.Tensor) -> th.Tensor:
        """:param x: (n_agents, batch, act_dim) the last layer's output; :return: the actions, scaled to [-1, 1]"""
        axes = th.tanh(x[..., [2, 4]] - x[..., [1, 3]])  # (n_agents, batch, 2): x and y
        sides = th.stack([th.relu(-axes), th.relu(axes)], dim=-1).flatten(-2)  # left, right, down, up in [0, 1]
        movement = th.cat([th.zeros_like(axes[..., :1]), sides], dim=-1) * 2.0 - 1.0  # [0, 1] -> [-1, 1]
        return th.cat([movement, th.tanh(x[..., 5:])], dim=-1) * self.width_mask

    def saturation(self, actions: th.Tensor) -> th.Tensor:
        """
        :param actions: (n_agents, batch, act_dim) this head's output
        :return: the share of the axes (and of the entries after the fifth) within 5% of their bound: the no-op and
            the idle side of each axis sit on theirs by design
        """
        axes = (actions[..., [2, 4]] - actions[..., [1, 3]]) / 2.0  # x and y, in [-1, 1]
        rest_mask = self.width_mask[..., 5:]
        saturated = (axes.abs() >= 0.95).sum() + ((actions[..., 5:].abs() >= 0.95) * rest_mask).sum()
        return saturated / ((2 * actions.shape[0] + rest_mask.sum()) * actions.shape[1])


class CategoricalActions(nn.Module):
    """
    The output of actors of discrete actions: logits, with padded choices at :data:`PADDED_LOGIT`; and the ways
    to turn logits into the one-hot actions the critics read.

    :param layout: the agents' sizes (discrete)
    """

    width_mask: th.Tensor
    sub_mask: th.Tensor

    def __init__(self, layout: AgentLayout):
        super().__init__()
        if not layout.discrete:
            raise ValueError(f"CategoricalActions is for discrete actions; the layout has {layout.describe()}.")
        n, self.n_sub, self.n_choices = layout.n_agents, layout.max_act_dim, layout.n_choices
        mask = th.as_tensor(layout.width_mask()).view(n, 1, self.n_sub, self.n_choices)
        self.register_buffer("width_mask", mask.flatten(-2), persistent=False)  # (n_agents, 1, width)
        sub_mask = th.as_tensor(layout.entry_mask(), dtype=mask.dtype).unsqueeze(1)
        self.register_buffer("sub_mask", sub_mask, persistent=False)  # (n_agents, 1, n_sub)

    def forward(self, x: th.Tensor) -> th.Tensor:
        """:param x: (n_agents, batch, width) the last layer's output; :return: the logits, padded choices masked"""
        return x.masked_fill(self.width_mask == 0, PADDED_LOGIT)

    def _blocks(self, logits: th.Tensor) -> th.Tensor:
        return logits.unflatten(-1, (self.n_sub, self.n_choices))

    def one_hot(self, index: th.Tensor) -> th.Tensor:
        """:param index: (n_agents, batch, n_sub) choices; :return: their one-hot actions (n_agents, batch, width)"""
        return one_hot_actions(index, self.n_choices, self.sub_mask)

    def index(self, logits: th.Tensor, noise: th.Tensor | None = None) -> th.Tensor:
        """
        :param logits: (n_agents, batch, width)
        :param noise: added to the logits first (Gumbel noise: a sample of the categorical), or None (the argmax)
        :return: (n_agents, batch, n_sub) the chosen choice of each sub-action (0 on padded sub-actions)
        """
        blocks = self._blocks(logits if noise is None else logits + noise)
        return blocks.argmax(dim=-1) * self.sub_mask.long()

    def greedy(self, logits: th.Tensor, noise_scale: float = 0.0, noise_clip: float = math.inf) -> th.Tensor:
        """
        The one-hot argmax; with ``noise_scale > 0``, of the logits plus clipped Gumbel noise (MATD3's target policy
        smoothing for discrete actions: ``noise_scale`` 1 and no clip would sample the target policy's categorical).

        :param logits: (n_agents, batch, width)
        :param noise_scale: scale of the Gumbel noise on the logits
        :param noise_clip: the scaled noise is clipped to [-clip, clip], as TD3 clips its Gaussian (0: no noise;
            ``math.inf``: no clip)
        :return: one-hot actions, (n_agents, batch, width)
        """
        noise = None
        if noise_scale > 0:
            noise = (sample_gumbel(logits.shape, logits) * noise_scale).clamp(-noise_clip, noise_clip)
        return self.one_hot(self.index(logits, noise))

    def sample(self, logits: th.Tensor) -> th.Tensor:
        """A one-hot sample of the categorical of each sub-action (the Gumbel-max trick), (n_agents, batch, width)."""
        return self.one_hot(self.index(logits, sample_gumbel(logits.shape, logits)))

    def straight_through(self, logits: th.Tensor, temperature: float, gumbel: th.Tensor | None = None) -> th.Tensor:
        """
        The straight-through Gumbel-softmax (Jang et al., 2017): a hard one-hot sample forward, the gradient of the
        relaxed sample ``softmax((logits + g) / temperature)`` backward.

        :param logits: (n_agents, batch, width)
        :param temperature: the relaxation's temperature (lower: closer to the hard sample, noisier gradients)
        :param gumbel: the Gumbel noise ``g`` (None: drawn from torch's generator)
        :return: one-hot actions whose gradient is the relaxed sample's, (n_agents, batch, width)
        """
        g = sample_gumbel(logits.shape, logits) if gumbel is None else gumbel
        soft = th.softmax(self._blocks(logits + g) / temperature, dim=-1).flatten(-2) * self.width_mask
        hard = self.one_hot(self.index(logits, g))
        return soft + (hard - soft).detach()


def make_action_head(layout: AgentLayout, movement_axes: bool = False) -> BoxActions | CategoricalActions:
    """
    The actors' output layer for the layout's actions.

    :param layout: the agents' sizes
    :param movement_axes: MPE's movement actions from one signed value per axis (:class:`MovementAxesActions`)
    :return: the layer
    """
    if movement_axes:
        return MovementAxesActions(layout)
    return CategoricalActions(layout) if layout.discrete else BoxActions(layout)


def sample_choices(logits: np.ndarray, layout: AgentLayout, rng: np.random.Generator) -> np.ndarray:
    """
    Samples of the actors' categoricals for acting (the Gumbel-max trick), from a numpy generator.

    :param logits: (..., n_agents, width) with padded choices at :data:`PADDED_LOGIT`
    :param layout: the agents' sizes
    :param rng: the generator
    :return: (..., n_agents, max_act_dim) the choices (0 on padded sub-actions)
    """
    blocks = logits.reshape(*logits.shape[:-1], layout.max_act_dim, layout.n_choices)
    choices = np.argmax(blocks + rng.gumbel(size=blocks.shape).astype(np.float32), axis=-1)
    return choices * layout.entry_mask()
