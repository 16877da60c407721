"""
What every sequence actor shares: the actor over a window of each agent's last observations, and the policy that
keeps the rolling windows at execution. The kinds (:mod:`.lstm`, :mod:`.gru`, :mod:`.attention`) add their extractor
and their own hyperparameters.

The actor of agent a decides u_a at step t from its last ``seq_len`` observations (paper section
"MADDPG-LSTMactor"); the critics stay MLPs on the current step. At execution the rolling window is the policy's
``state``, passed through ``predict(obs, state, episode_start)`` the way sb3-contrib's RecurrentPPO passes LSTM
states, and reset where ``episode_start`` is true.
"""

from abc import abstractmethod
from collections.abc import Callable
from typing import Any, ClassVar, cast

import numpy as np
import torch as th
from stable_baselines3.common.type_aliases import PyTorchObs
from torch import nn

from sb3_marl.common.agent_groups import AgentGrouping, AgentGroups
from sb3_marl.common.agent_layout import AgentLayout
from sb3_marl.common.distributions import make_action_head
from sb3_marl.common.policies import AgentActor, MultiAgentPolicy
from sb3_marl.common.torch_layers import AgentMlp

#: the policy state of sequence policies: windows (n_copies, n_agents, seq_len, obs_dim) and mask (n_copies, seq_len)
WindowState = tuple[np.ndarray, np.ndarray]


class SequenceActor(AgentActor):
    """
    The sequence actors of all agents: ``(windows, mask) -> actions`` with windows (n_agents, batch, seq_len,
    obs_dim), mask (batch, seq_len) True on real steps, actions (n_agents, batch, act_width) in [-1, 1] (discrete
    actions: logits), read from the last (current) position of the window.

    :param layout: the agents' sizes
    :param make_extractor: ``(n_groups, input_dim) -> extractor``, the sequence extractor (a module
        ``(windows, mask) -> (n_groups, batch, features_dim)`` with a ``features_dim``), as the policy's kind builds it
    :param net_arch: hidden layers of the MLP head after the sequence extractor
    :param activation_fn: activation of the head
    :param groups: the agents that share one network (None: none do)
    :param agent_id: shared networks read each agent's one-hot position in its group beside every observation
    :param movement_axes: MPE's movement actions from one signed value per axis
        (:class:`~sb3_marl.common.distributions.MovementAxesActions`)
    """

    def __init__(
        self,
        layout: AgentLayout,
        make_extractor: Callable[[int, int], nn.Module],
        net_arch: list[int],
        activation_fn: type[nn.Module],
        groups: AgentGroups | None = None,
        agent_id: bool = True,
        movement_axes: bool = False,
    ):
        super().__init__()
        groups = groups or AgentGroups.separate(layout.n_agents)
        self.grouping = AgentGrouping(groups, agent_id=agent_id and groups.shared)
        n, in_dim = groups.n_groups, layout.max_obs_dim + self.grouping.id_dim
        self.extractor = make_extractor(n, in_dim)
        features_dim: int = getattr(self.extractor, "features_dim")  # noqa: B009 (every extractor's, see above)
        self.head = AgentMlp(n, features_dim, layout.act_width, net_arch, activation_fn)
        self.action_head = make_action_head(layout, movement_axes)

    def pre_squash(self, windows: th.Tensor, mask: th.Tensor | None = None) -> th.Tensor:
        """
        :param windows: (n_agents, batch, seq_len, obs_dim)
        :param mask: (batch, seq_len), True on real steps; None: every step is real
        :return: the head's output, before the action head (pre-``tanh`` values, or unmasked logits),
            (n_agents, batch, act_width)
        """
        if mask is None:
            mask = th.ones(windows.shape[1], windows.shape[2], dtype=th.bool, device=windows.device)
        grouping = self.grouping
        stacked_mask = mask.repeat(grouping.size, 1) if grouping.size > 1 else mask  # a group's agents along the batch
        features = self.extractor(grouping.stack(grouping.with_id(windows)), stacked_mask)
        return grouping.unstack(self.head(features))


class SequencePolicy(MultiAgentPolicy):
    """
    Sequence actors and MLP critics (see :class:`~sb3_marl.common.policies.MultiAgentPolicy` for the other
    parameters). A kind subclasses it with :attr:`kind`, its own hyperparameters as keyword arguments, which it passes
    on as ``extractor_kwargs``, and :meth:`make_extractor`.

    :param seq_len: window length (set by the algorithm's ``seq_len``)
    :param extractor_kwargs: the kind's hyperparameters, as :meth:`make_extractor` takes them
    """

    #: the sequence extractor's name (the registry's key, :data:`sb3_marl.common.sequence.SEQUENCE_POLICIES`)
    kind: ClassVar[str]
    #: the shortest window at which the actor's update runs faster with bfloat16 products (None: at none measured)
    bf16_min_seq_len: ClassVar[int | None] = None

    def __init__(self, *args: Any, seq_len: int = 5, extractor_kwargs: dict[str, Any], **kwargs: Any):
        if isinstance(seq_len, bool) or not isinstance(seq_len, int) or seq_len < 1:
            raise ValueError(f"seq_len is the window length: an integer >= 1, got {seq_len!r}.")
        super().__init__(*args, actor_kwargs={"seq_len": seq_len, **extractor_kwargs}, **kwargs)

    @property
    def seq_len(self) -> int:
        """The window length."""
        return self.actor_kwargs["seq_len"]

    def bf16_gains(self) -> frozenset[str]:
        gains = super().bf16_gains()
        if self.bf16_min_seq_len is not None and self.seq_len >= self.bf16_min_seq_len:
            gains |= {"actor"}
        return gains

    @abstractmethod
    def make_extractor(self, n_groups: int, input_dim: int, **extractor_kwargs: Any) -> nn.Module:
        """
        The sequence extractor of this kind.

        :param n_groups: the agents (or groups sharing one network)
        :param input_dim: the size of each window step
        :param extractor_kwargs: the kind's hyperparameters
        :return: a module ``(windows, mask) -> (n_groups, batch, features_dim)`` with a ``features_dim``
        """

    def _make_actor(self, net_arch: list[int]) -> AgentActor:
        extractor_kwargs = {key: value for key, value in self.actor_kwargs.items() if key != "seq_len"}
        return SequenceActor(
            self.layout,
            lambda n_groups, input_dim: self.make_extractor(n_groups, input_dim, **extractor_kwargs),
            net_arch,
            self.activation_fn,
            self.actor_groups,
            self.agent_id,
            self.movement_axes,
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(self.actor_kwargs)
        return data

    def _predict(self, observation: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        """
        :param observation: windows (n_agents, batch, seq_len, obs_dim), every step real; or the current
            observations (n_agents, batch, obs_dim) alone, read as the first step of an episode (the window holds
            nothing else)
        :param deterministic: for discrete actions, the argmax rather than a sample (Box actions are deterministic)
        :return: scaled actions in [-1, 1], (n_agents, batch, act_dim); discrete ones one-hot (n_agents, batch,
            act_width)
        """
        assert isinstance(observation, th.Tensor)  # the observation space is a Box: no dict observations
        if observation.dim() == 3:
            n_agents, batch, obs_dim = observation.shape
            windows = observation.new_zeros(n_agents, batch, self.seq_len, obs_dim)
            windows[:, :, -1] = observation
            mask = th.zeros(batch, self.seq_len, dtype=th.bool, device=observation.device)
            mask[:, -1] = True
            return self._as_actions(self.actor(windows, mask), deterministic)
        return self._as_actions(self.actor(observation), deterministic)

    def advance_state(
        self, observation: np.ndarray, state: tuple[np.ndarray, ...] | None, episode_start: np.ndarray | None
    ) -> WindowState:
        """
        Roll each copy's window by one step and append ``observation``; where an episode starts, first clear it.

        :param observation: (n_copies, n_agents, obs_dim)
        :param state: ``(windows, mask)`` or None (empty windows)
        :param episode_start: (n_copies * n_agents,) per slot, (n_copies,) per copy, a single bool, or None
        :return: the new ``(windows, mask)`` (new arrays: the caller's state is not modified)
        """
        n_copies, n_agents, obs_dim = observation.shape
        shape = (n_copies, n_agents, self.seq_len, obs_dim)
        if state is None:
            windows, mask = np.zeros(shape, dtype=np.float32), np.zeros((n_copies, self.seq_len), dtype=bool)
        else:
            windows, mask = state
            if windows.shape != shape or mask.shape != (n_copies, self.seq_len):
                raise ValueError(
                    f"The policy state holds windows of shape {windows.shape} and a mask of shape {mask.shape}, but "
                    f"these observations need {shape} and {(n_copies, self.seq_len)}: pass the state that predict "
                    "returned for the same env, or None to start afresh."
                )
        windows = np.concatenate([windows[:, :, 1:], observation[:, :, None]], axis=2)
        mask = np.concatenate([mask[:, 1:], np.ones((n_copies, 1), dtype=bool)], axis=1)
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).ravel()
            if starts.size == n_copies * n_agents:
                starts = cast(np.ndarray, starts.reshape(n_copies, n_agents).any(axis=1))  # 2-D in: an array out
            starts = np.broadcast_to(starts, (n_copies,))
            # Only the current observation survives an episode start.
            windows[starts, :, :-1] = 0.0
            mask[starts, :-1] = False
        return windows, mask

    def _actor_inputs(self, observation: np.ndarray, state: tuple[np.ndarray, ...] | None) -> tuple[th.Tensor, ...]:
        assert state is not None
        windows, mask = state
        return (
            th.as_tensor(windows, device=self.device).transpose(0, 1),  # (n_agents, n_copies, seq_len, obs_dim)
            th.as_tensor(mask, device=self.device),
        )
