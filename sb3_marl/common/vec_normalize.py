"""Observation, state and reward normalisation over the multi-agent VecEnv: SB3's ``VecNormalize``, per agent."""

from __future__ import annotations

import pickle
from copy import deepcopy
from typing import Any

import cloudpickle
import numpy as np
import torch as th
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_marl.common.agent_layout import AgentLayout
from sb3_marl.common.vec_env import MultiAgentStepReturn, MultiAgentVecEnv


class MultiAgentVecNormalize(VecNormalize):
    """
    SB3's ``VecNormalize`` for a :class:`~sb3_marl.common.vec_env.MultiAgentVecEnv`: running means and variances
    of each agent's observation (its own statistics, as agents see different things), of the global state the
    critics read, and of the discounted return, which scales the rewards.

    What differs from SB3's (which would pool every agent's observations as one env's):

    - ``obs_rms`` has shape ``(n_agents, max_obs_dim)``; the padding entries of uneven observations stay 0;
    - ``state_rms`` normalises :meth:`get_state` (``norm_state``); :meth:`get_original_state` is the env's;
    - the rewards of all agents share one scale (the standard deviation of every slot's discounted return), so a
      team reward summed or averaged over agents (FACMAC's) is the sum or mean of the scaled rewards, and the
      agents' rewards keep their ratios;
    - the infos keep the env's raw ``terminal_observation`` and ``terminal_state``: the algorithms store raw
      transitions and normalise them when they sample (as SB3's off-policy algorithms do with ``VecNormalize``),
      so every stored step is read with the current statistics.

    The algorithms save the statistics with the model (``model.save``) and in training checkpoints;
    :func:`sb3_marl.evaluate_policy` and :class:`~sb3_marl.common.callbacks.MultiAgentEvalCallback` evaluate with
    them frozen (no update, raw rewards), on a raw env as well. ``model.predict`` takes normalised observations, as
    SB3's does: ``model.get_vec_normalize_env().normalize_obs(obs)``.

    :param venv: the multi-agent VecEnv
    :param training: update the statistics at every step (False: frozen)
    :param norm_obs: normalise the observations
    :param norm_state: normalise the global state
    :param norm_reward: scale the rewards by the running standard deviation of the discounted return
    :param clip_obs: bound of the normalised observations and states
    :param clip_reward: bound of the scaled rewards
    :param gamma: the discount of the return whose scale divides the rewards (the algorithm's, ideally)
    :param epsilon: added to the variances
    """

    venv: MultiAgentVecEnv
    obs_rms: RunningMeanStd  # type: ignore[assignment]  # one array: no dict observations here

    def __init__(
        self,
        venv: MultiAgentVecEnv,
        training: bool = True,
        norm_obs: bool = True,
        norm_state: bool = True,
        norm_reward: bool = True,
        clip_obs: float = 10.0,
        clip_reward: float = 10.0,
        gamma: float = 0.99,
        epsilon: float = 1e-8,
    ):
        if not isinstance(venv, MultiAgentVecEnv):
            raise TypeError(
                f"MultiAgentVecNormalize wraps a MultiAgentVecEnv (sb3_marl.make_vec_env), got {type(venv).__name__}."
            )
        super().__init__(venv, training, norm_obs, norm_reward, clip_obs, clip_reward, gamma, epsilon)
        lay = venv.layout
        self.obs_rms = RunningMeanStd(shape=(lay.n_agents, lay.max_obs_dim))
        self.norm_state = norm_state
        self.state_rms = RunningMeanStd(shape=(lay.state_dim,))

    # --- the multi-agent VecEnv's interface, forwarded ------------------------------------------------------------
    @property
    def layout(self) -> AgentLayout:
        """The wrapped env's agents and spaces."""
        return self.venv.layout

    @property
    def n_copies(self) -> int:
        return self.venv.n_copies

    @property
    def n_agents(self) -> int:
        return self.venv.n_agents

    @property
    def agents(self) -> tuple[str, ...]:
        return self.venv.agents

    @property
    def envs(self) -> list[Any]:
        return self.venv.envs

    @property
    def monitor_rows(self) -> int:
        return self.venv.monitor_rows

    def set_venv(self, venv: VecEnv) -> None:
        """SB3's, also checking that the statistics are of this env's agents and state."""
        if not isinstance(venv, MultiAgentVecEnv):
            raise TypeError(f"MultiAgentVecNormalize wraps a MultiAgentVecEnv, got {type(venv).__name__}.")
        lay = venv.layout
        if self.obs_rms.mean.shape != (lay.n_agents, lay.max_obs_dim) or self.state_rms.mean.shape != (lay.state_dim,):
            raise ValueError(
                f"The normalisation statistics are of {self.obs_rms.mean.shape[0]} agents with observations of "
                f"{self.obs_rms.mean.shape[1]} and a state of {self.state_rms.mean.shape[0]}; the env has "
                f"{lay.describe()}."
            )
        super().set_venv(venv)

    def __getstate__(self) -> dict[str, Any]:
        """SB3's: everything but the wrapped env and what depends on it (also once detached, as a loaded one is)."""
        state = self.__dict__.copy()
        for name in ("venv", "class_attributes", "returns"):
            state.pop(name, None)
        return state

    def frozen(self, venv: MultiAgentVecEnv) -> MultiAgentVecNormalize:
        """
        :param venv: another multi-agent VecEnv of the same agents
        :return: a copy of these statistics over ``venv``, frozen (no update) and with raw rewards: for evaluation
        """
        copy = pickle.loads(pickle.dumps(self))  # without the wrapped env
        copy.set_venv(venv)
        copy.training, copy.norm_reward = False, False
        return copy

    def sync_from(self, other: MultiAgentVecNormalize) -> None:
        """Take ``other``'s statistics (SB3's ``sync_envs_normalization``, with the state's)."""
        self.obs_rms, self.state_rms = deepcopy(other.obs_rms), deepcopy(other.state_rms)
        self.ret_rms = deepcopy(other.ret_rms)

    # --- stepping ---------------------------------------------------------------------------------------------------
    def _grouped(self, obs: np.ndarray) -> np.ndarray:
        """Observations of any leading shape, slot rows or (..., n_agents, obs_dim), as (-1, n_agents, obs_dim)."""
        return np.asarray(obs).reshape(-1, self.obs_rms.mean.shape[0], self.obs_rms.mean.shape[1])

    def _update(self, obs: np.ndarray, state: np.ndarray) -> None:
        if self.training and self.norm_obs:
            self.obs_rms.update(self._grouped(obs))
        if self.training and self.norm_state:
            self.state_rms.update(state)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self.old_obs = obs
        self.returns = np.zeros(self.num_envs)
        self._update(obs, self.venv.get_state())
        return self.normalize_obs(obs)

    def step(self, actions: np.ndarray) -> MultiAgentStepReturn:
        # VecEnv.step, typed with the multi-agent VecEnv's return
        self.step_async(actions)
        return self.step_wait()

    def get_original_obs(self) -> np.ndarray:
        """:return: the env's observations of the last step or reset, (n_copies * n_agents, obs_dim)"""
        return np.array(self.old_obs)

    def step_wait(self) -> MultiAgentStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        self.old_obs, self.old_reward = obs, rewards
        self._update(obs, self.venv.get_state())
        if self.training:
            self._update_reward(rewards)
        self.returns[dones] = 0
        return self.normalize_obs(obs), self.normalize_reward(rewards), dones, infos

    # --- normalising ------------------------------------------------------------------------------------------------
    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:  # type: ignore[override]
        """
        :param obs: slot rows ``(n_copies * n_agents, obs_dim)`` or ``(..., n_agents, obs_dim)``
        :return: each agent's observations normalised by its own statistics, in the same shape (no update)
        """
        if not self.norm_obs:
            return np.array(obs, dtype=np.float32)
        return self._normalize_obs(self._grouped(obs), self.obs_rms).astype(np.float32).reshape(np.shape(obs))

    def unnormalize_obs(self, obs: np.ndarray) -> np.ndarray:  # type: ignore[override]
        if not self.norm_obs:
            return np.array(obs)
        return self._unnormalize_obs(self._grouped(obs), self.obs_rms).reshape(np.shape(obs))

    def normalize_state(self, state: np.ndarray) -> np.ndarray:
        """:return: the global states ``(..., state_dim)`` normalised (no update)"""
        if not self.norm_state:
            return np.array(state, dtype=np.float32)
        return self._normalize_obs(np.asarray(state), self.state_rms).astype(np.float32)

    def get_state(self) -> np.ndarray:
        """:return: the current global state of every copy, normalised, (n_copies, state_dim)"""
        return self.normalize_state(self.venv.get_state())

    def get_original_state(self) -> np.ndarray:
        """:return: the env's current global state of every copy, (n_copies, state_dim)"""
        return self.venv.get_state()

    def _normalize_tensor(self, x: th.Tensor, rms: RunningMeanStd) -> th.Tensor:
        """SB3's ``_normalize_obs`` in torch, on the tensor's device and dtype."""
        mean = th.as_tensor(rms.mean, dtype=x.dtype, device=x.device)
        std = th.as_tensor(np.sqrt(rms.var + self.epsilon), dtype=x.dtype, device=x.device)
        return ((x - mean) / std).clamp(-self.clip_obs, self.clip_obs)

    def normalize_obs_tensor(self, obs: th.Tensor) -> th.Tensor:
        """:return: ``obs`` of shape ``(..., n_agents, obs_dim)`` normalised, in torch (the replay buffer's samples)"""
        return self._normalize_tensor(obs, self.obs_rms) if self.norm_obs else obs

    def normalize_state_tensor(self, state: th.Tensor) -> th.Tensor:
        """:return: global states ``(..., state_dim)`` normalised, in torch"""
        return self._normalize_tensor(state, self.state_rms) if self.norm_state else state

    def normalize_reward_tensor(self, reward: th.Tensor) -> th.Tensor:
        """:return: rewards scaled as ``normalize_reward`` does, in torch"""
        if not self.norm_reward:
            return reward
        return (reward / float(np.sqrt(self.ret_rms.var + self.epsilon))).clamp(-self.clip_reward, self.clip_reward)

    # --- checkpoints ------------------------------------------------------------------------------------------------
    #: what a training checkpoint keeps besides the env: the statistics and what the next step reads
    _SNAPSHOT_FIELDS = ("obs_rms", "state_rms", "ret_rms", "returns", "old_obs", "old_reward")

    def snapshot(self) -> bytes:
        """
        The wrapped env's :meth:`~sb3_marl.common.vec_env.MultiAgentVecEnv.snapshot`, with the statistics under
        ``"normalizer"``.
        """
        snapshot = pickle.loads(self.venv.snapshot())
        snapshot["normalizer"] = {"settings": self.settings(), **{name: getattr(self, name) for name in self._SNAPSHOT_FIELDS}}
        return cloudpickle.dumps(snapshot)

    def restore_snapshot(self, snapshot: bytes) -> None:
        """Continue from :meth:`snapshot`: the env's copies and the statistics."""
        self.venv.restore_snapshot(snapshot)
        saved = pickle.loads(snapshot).get("normalizer")
        if saved is None:
            raise ValueError("The env snapshot has no normalisation statistics: it was not of a normalised env.")
        for name in self._SNAPSHOT_FIELDS:
            setattr(self, name, deepcopy(saved[name]))

    def settings(self) -> dict[str, Any]:
        """:return: the constructor's arguments but the env (to rebuild it around a new one)"""
        names = ("training", "norm_obs", "norm_state", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
        return {name: getattr(self, name) for name in names}
