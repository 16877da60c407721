"""Replay buffers that store joint transitions: all agents of one env copy at one step, plus the global state."""

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import BaseBuffer, ReplayBuffer
from stable_baselines3.common.vec_env import VecNormalize

from sb3_marl.common.type_aliases import MultiAgentReplayBufferSamples
from sb3_marl.common.vec_env import AgentLayout


class MultiAgentReplayBuffer(ReplayBuffer):
    """
    Replay buffer of joint transitions, arrays shaped ``(buffer_size, n_copies, n_agents, ...)``, so that a
    sample is always one aligned joint transition. ``buffer_size`` counts env-copy steps (one step of one
    env copy, all agents), as the algorithms count timesteps.

    Time-limit truncations are not terminal (``TimeLimit.truncated`` in the infos), as in SB3's
    ``ReplayBuffer`` with ``handle_timeout_termination=True``.

    :param buffer_size: maximum number of joint transitions
    :param observation_space: the VecEnv's (padded) observation space
    :param action_space: the VecEnv's (padded) action space
    :param layout: the agents' sizes
    :param device: PyTorch device of the sampled tensors
    :param n_envs: number of env copies
    :param optimize_memory_usage: not supported (must be False)
    :param handle_timeout_termination: bootstrap through time-limit truncations
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        layout: AgentLayout,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
    ):
        if optimize_memory_usage:
            raise ValueError("MultiAgentReplayBuffer does not support optimize_memory_usage=True.")
        BaseBuffer.__init__(self, buffer_size, observation_space, action_space, device, n_envs=n_envs)
        self.buffer_size = max(buffer_size // n_envs, 1)
        self.layout = layout
        self.optimize_memory_usage = False
        self.handle_timeout_termination = handle_timeout_termination
        shape = (self.buffer_size, n_envs, layout.n_agents)
        self.observations = np.zeros((*shape, layout.max_obs_dim), dtype=np.float32)
        self.next_observations = np.zeros((*shape, layout.max_obs_dim), dtype=np.float32)
        self.actions = np.zeros((*shape, layout.max_act_dim), dtype=np.float32)
        self.rewards = np.zeros(shape, dtype=np.float32)
        self.dones = np.zeros(shape, dtype=np.float32)
        self.timeouts = np.zeros(shape, dtype=np.float32)
        self.states = np.zeros((self.buffer_size, n_envs, layout.state_dim), dtype=np.float32)
        self.next_states = np.zeros((self.buffer_size, n_envs, layout.state_dim), dtype=np.float32)

    @property
    def nbytes(self) -> int:
        """Bytes held by the stored arrays."""
        arrays = (self.observations, self.next_observations, self.actions, self.rewards, self.dones, self.timeouts)
        return sum(x.nbytes for x in arrays) + self.states.nbytes + self.next_states.nbytes

    def add(  # type: ignore[override]
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
        state: np.ndarray,
        next_state: np.ndarray,
    ) -> None:
        """
        Store one step of every env copy.

        :param obs: (n_copies * n_agents, obs_dim) in slot order (or already (n_copies, n_agents, obs_dim))
        :param next_obs: same shape, with terminal observations where an episode ended
        :param action: scaled actions, (n_copies, n_agents, act_dim) or flat per slot
        :param reward: (n_copies * n_agents,)
        :param done: (n_copies * n_agents,) episode ends (terminated or truncated)
        :param infos: one dict per slot (``TimeLimit.truncated``)
        :param state: (n_copies, state_dim) global state before the step
        :param next_state: (n_copies, state_dim) global state after it (terminal state where an episode ended)
        """
        n_envs, n_agents = self.n_envs, self.layout.n_agents
        pos = self.pos
        self.observations[pos] = np.asarray(obs).reshape(n_envs, n_agents, -1)
        self.next_observations[pos] = np.asarray(next_obs).reshape(n_envs, n_agents, -1)
        self.actions[pos] = np.asarray(action).reshape(n_envs, n_agents, -1)
        self.rewards[pos] = np.asarray(reward).reshape(n_envs, n_agents)
        self.dones[pos] = np.asarray(done).reshape(n_envs, n_agents)
        self.states[pos] = state
        self.next_states[pos] = next_state
        if self.handle_timeout_termination:
            self.timeouts[pos] = np.array([info.get("TimeLimit.truncated", False) for info in infos]).reshape(
                n_envs, n_agents
            )
        self.pos += 1
        if self.pos == self.buffer_size:
            self.full = True
            self.pos = 0

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> MultiAgentReplayBufferSamples:  # type: ignore[override]
        upper = self.buffer_size if self.full else self.pos
        batch_inds = np.random.randint(0, upper, size=batch_size)
        return self._get_samples(batch_inds, env=env)

    def _get_samples(  # type: ignore[override]
        self, batch_inds: np.ndarray, env: VecNormalize | None = None
    ) -> MultiAgentReplayBufferSamples:
        env_inds = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        idx = (batch_inds, env_inds)

        def agent_major(x: np.ndarray) -> th.Tensor:
            # (batch, n_agents, ...) -> (n_agents, batch, ...)
            return th.as_tensor(np.ascontiguousarray(np.swapaxes(x, 0, 1)), device=self.device)

        dones = self.dones[idx] * (1.0 - self.timeouts[idx])
        return MultiAgentReplayBufferSamples(
            observations=agent_major(self.observations[idx]),
            actions=agent_major(self.actions[idx]),
            next_observations=agent_major(self.next_observations[idx]),
            states=th.as_tensor(self.states[idx], device=self.device),
            next_states=th.as_tensor(self.next_states[idx], device=self.device),
            dones=agent_major(dones),
            rewards=agent_major(self.rewards[idx]),
        )
