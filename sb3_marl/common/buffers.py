"""Replay buffers that store joint transitions: all agents of one env copy at one step, plus the global state."""

import warnings
from typing import Any, cast

import numpy as np
import psutil
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import BaseBuffer, ReplayBuffer
from stable_baselines3.common.vec_env import VecNormalize

from sb3_marl.common.agent_layout import AgentLayout
from sb3_marl.common.distributions import one_hot_actions
from sb3_marl.common.type_aliases import MultiAgentReplayBufferSamples
from sb3_marl.common.vec_normalize import MultiAgentVecNormalize


def _torch_dtype(dtype: np.dtype) -> th.dtype:
    """The tensor type of a stored numpy type: unsigned types wider than 8 bits (which torch hardly supports) as int64."""
    if dtype.kind == "u" and dtype.itemsize > 1:
        return th.int64
    return th.from_numpy(np.zeros(0, dtype=dtype)).dtype


def _numpy_dtype(array: np.ndarray | th.Tensor) -> np.dtype:
    return array.dtype if isinstance(array, np.ndarray) else th.zeros(0, dtype=array.dtype).numpy().dtype


def _action_dtype(layout: AgentLayout) -> np.dtype:
    """Discrete actions are stored as their choices, in the smallest integer type (the critics read them one-hot)."""
    return np.dtype(np.min_scalar_type(layout.n_choices - 1) if layout.discrete else np.float32)


def _to_numpy(array: np.ndarray | th.Tensor) -> np.ndarray:
    return array if isinstance(array, np.ndarray) else array.cpu().numpy()


class MultiAgentReplayBuffer(ReplayBuffer):
    """
    Replay buffer of joint transitions, arrays shaped ``(buffer_size, n_copies, n_agents, ...)``, so that a
    sample is always one aligned joint transition. ``buffer_size`` counts env-copy steps (one step of one
    env copy, all agents), as the algorithms count timesteps. ``n_envs`` is the VecEnv's number of slots
    (``n_copies * n_agents``), as everywhere in SB3.

    Time-limit truncations are not terminal (``TimeLimit.truncated`` in the infos), as in SB3's
    ``ReplayBuffer`` with ``handle_timeout_termination=True``. Samples are drawn from ``rng`` (the algorithm
    sets it to the model's generator).

    With ``device_storage`` the arrays are torch tensors on ``device`` and samples are gathered there by torch
    indexing: on a GPU no sample crosses to the host and back, only the indices and each added step cross. The
    samples are the same as with numpy storage.

    :param buffer_size: maximum number of joint transitions (at least 1)
    :param observation_space: the VecEnv's (padded) observation space
    :param action_space: the VecEnv's (padded) action space
    :param layout: the agents' sizes
    :param device: PyTorch device of the sampled tensors
    :param n_copies: number of env copies
    :param optimize_memory_usage: not supported (must be False)
    :param handle_timeout_termination: bootstrap through time-limit truncations
    :param device_storage: keep the arrays on ``device`` (see above); None: when ``device`` is a GPU
    """

    #: the stored arrays, each shaped (buffer_size, n_copies, ...)
    array_names: tuple[str, ...] = (
        "observations",
        "next_observations",
        "actions",
        "rewards",
        "dones",
        "timeouts",
        "states",
        "next_states",
    )

    #: the arrays are tensors on the device (a class default for buffers pickled before the option existed)
    device_storage: bool = False
    #: the stored arrays: numpy, or tensors on the device with ``device_storage``
    observations: np.ndarray | th.Tensor  # type: ignore[assignment]
    next_observations: np.ndarray | th.Tensor  # type: ignore[assignment]
    actions: np.ndarray | th.Tensor  # type: ignore[assignment]
    rewards: np.ndarray | th.Tensor  # type: ignore[assignment]
    dones: np.ndarray | th.Tensor  # type: ignore[assignment]
    timeouts: np.ndarray | th.Tensor  # type: ignore[assignment]
    states: np.ndarray | th.Tensor
    next_states: np.ndarray | th.Tensor

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        layout: AgentLayout,
        device: th.device | str = "auto",
        n_copies: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        device_storage: bool | None = None,
        n_steps: int = 1,
        gamma: float = 0.99,
    ):
        if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
            raise ValueError(f"n_steps is the length of the n-step returns: an integer >= 1, got {n_steps!r}.")
        if optimize_memory_usage:
            raise ValueError("MultiAgentReplayBuffer does not support optimize_memory_usage=True.")
        if n_copies < 1:
            raise ValueError(f"n_copies must be at least 1, got {n_copies}.")
        if buffer_size < 1:
            raise ValueError(f"buffer_size is the number of joint transitions kept: at least 1, got {buffer_size}.")
        BaseBuffer.__init__(self, buffer_size, observation_space, action_space, device, n_envs=n_copies * layout.n_agents)
        mem_available = psutil.virtual_memory().available  # before the arrays take it, as SB3 measures it
        self.n_copies = n_copies
        self.device_storage = self.device.type == "cuda" if device_storage is None else device_storage
        self.buffer_size = max(buffer_size // n_copies, 1)
        self.layout = layout
        self.optimize_memory_usage = False
        self.handle_timeout_termination = handle_timeout_termination
        self.rng = np.random.default_rng()
        self.n_steps, self.gamma = n_steps, gamma
        #: the algorithm whose rollouts fill it (FACMAC stores the team reward for every agent)
        self.filled_by: str | None = None
        try:
            shape = (self.buffer_size, n_copies, layout.n_agents)
            self.observations = self._zeros((*shape, layout.max_obs_dim), np.float32)
            self.next_observations = self._zeros((*shape, layout.max_obs_dim), np.float32)
            self.actions = self._zeros((*shape, layout.max_act_dim), _action_dtype(layout))
            #: (n_agents, 1, max_act_dim): 1 on each agent's real discrete sub-actions (their one-hot blocks)
            self._sub_mask = layout.entry_mask().astype(np.float32)[:, None]
            self.rewards = self._zeros(shape, np.float32)
            self.dones = self._zeros(shape, np.float32)
            self.timeouts = self._zeros(shape, np.float32)
            # A state that is the joint observation (``layout.has_state`` False) is rebuilt from the observations at
            # sample time rather than stored twice: 44-48% of the bytes on the paper's scenarios and mpe2's envs.
            self.stores_states = layout.has_state
            if self.stores_states:
                self.states = self._zeros((self.buffer_size, n_copies, layout.state_dim), np.float32)
                self.next_states = self._zeros((self.buffer_size, n_copies, layout.state_dim), np.float32)
            else:
                self.array_names = tuple(name for name in self.array_names if name not in ("states", "next_states"))
                # the positions of the true observation entries in a (n_agents * max_obs_dim) row, in agent order
                self._state_index = np.concatenate(
                    [a * layout.max_obs_dim + np.arange(dim) for a, dim in enumerate(layout.obs_dims)]
                )
        except MemoryError as error:  # numpy's "Unable to allocate 3.14 TiB": say which setting asks for it
            needed = self._planned_bytes()
            raise MemoryError(
                f"buffer_size={buffer_size} needs {needed / 2**30:,.1f} GiB for its arrays "
                f"({self.buffer_size * n_copies:,} joint transitions of {needed / (self.buffer_size * n_copies):,.0f} "
                f"bytes), more than this machine can allocate ({mem_available / 2**30:,.1f} GiB available): lower "
                "buffer_size."
            ) from error
        self._check_memory(mem_available)

    def _planned_bytes(self) -> int:
        """The bytes of the stored arrays at full capacity, from their shapes (before they are allocated)."""
        layout, rows = self.layout, self.buffer_size * self.n_copies
        per_row = layout.n_agents * (2 * layout.max_obs_dim * 4 + layout.max_act_dim * _action_dtype(layout).itemsize + 3 * 4)
        if layout.has_state:
            per_row += 2 * layout.state_dim * 4
        return rows * per_row

    def _check_memory(self, mem_available: int) -> None:
        """
        SB3's check (``ReplayBuffer.__init__``, which this buffer does not call): warn when the arrays, at their
        full capacity, need more memory than the host has available. Numpy commits the pages as they are written,
        so an oversized buffer fails late, mid-run; the warning says so at creation. Device storage: the device's
        own allocator fails at once.
        """
        if self.device_storage and self.device.type != "cpu":
            return
        # a subclass's own arrays come after this (SequenceReplayBuffer's episode starts: one byte per row)
        total = sum(getattr(self, name).nbytes for name in self.array_names if hasattr(self, name))
        if total > mem_available:
            warnings.warn(
                "This system does not have apparently enough memory to store the complete replay buffer "
                f"{total / 1e9:.2f}GB > {mem_available / 1e9:.2f}GB ({self.buffer_size * self.n_copies} joint "
                f"transitions of {total / (self.buffer_size * self.n_copies):.0f} bytes): lower buffer_size.",
                stacklevel=2,
            )

    def _zeros(self, shape: tuple[int, ...], dtype: Any) -> np.ndarray | th.Tensor:
        """A stored array: numpy, or a tensor on the device with ``device_storage``."""
        if not self.device_storage:
            return np.zeros(shape, dtype=dtype)
        return th.zeros(shape, dtype=_torch_dtype(np.dtype(dtype)), device=self.device)

    def _write(self, array: np.ndarray | th.Tensor, rows: int | slice, value: np.ndarray) -> None:
        """``array[rows] = value``, for numpy and device storage."""
        if isinstance(array, np.ndarray):
            array[rows] = value
        else:
            array[rows] = th.as_tensor(value, device=array.device)

    def __getstate__(self) -> dict[str, Any]:
        # Pickled (``save_replay_buffer``, SB3's CheckpointCallback) as numpy arrays, so that the file loads on any
        # machine (the loading model puts them back on its device, ``place_storage``), and of the filled rows only,
        # as the training checkpoint stores them: the file grows with the stored steps, not with the capacity.
        state = self.__dict__.copy()
        rows = self.buffer_size if self.full else self.pos
        for name in self.array_names:
            state[name] = _to_numpy(state[name][:rows])
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        # Back to the full capacity; a file written before the filled rows only were pickled holds all of them, and
        # one written before n-step returns has no n_steps (the loading model sets its own, load_replay_buffer).
        self.__dict__.update({"n_steps": 1, "gamma": 0.99, **state})
        for name in self.array_names:
            filled = getattr(self, name)
            if len(filled) < self.buffer_size:
                array = np.zeros((self.buffer_size, *filled.shape[1:]), dtype=filled.dtype)
                array[: len(filled)] = filled
                setattr(self, name, array)

    def place_storage(self) -> None:
        """Put the arrays where ``device_storage`` and ``device`` say (after a load, or a change of device)."""
        for name in self.array_names:
            array = getattr(self, name)
            if name == "episode_starts":  # bookkeeping read by numpy (window masks): never moved
                continue
            if self.device_storage:
                setattr(self, name, th.as_tensor(array, dtype=_torch_dtype(_numpy_dtype(array)), device=self.device))
            elif isinstance(array, th.Tensor):
                setattr(self, name, _to_numpy(array))

    @property
    def nbytes(self) -> int:
        """Bytes held by the stored arrays."""
        return sum(getattr(self, name).nbytes for name in self.array_names)

    def filled_snapshot(self) -> dict[str, Any]:
        """
        The buffer's content, for a training checkpoint: the filled rows of every array only (its size grows with
        the stored steps, not the capacity), the write position, and what the next step needs.

        :return: ``{"arrays": {name: array}, "pos": ..., "full": ..., ...}``, for :meth:`restore_filled_snapshot`
        """
        rows = self.buffer_size if self.full else self.pos
        return {
            "arrays": {name: _to_numpy(getattr(self, name)[:rows]) for name in self.array_names},
            "pos": self.pos,
            "full": self.full,
            "n_copies": self.n_copies,
            "buffer_size": self.buffer_size,
            "layout": self.layout,
        }

    def restore_filled_snapshot(self, snapshot: dict[str, Any]) -> None:
        """
        Put back what :meth:`filled_snapshot` returned, into a buffer of the same capacity, copies and agents.

        :param snapshot: what :meth:`filled_snapshot` returned
        """
        mine = (self.buffer_size, self.n_copies, self.layout)
        saved = (snapshot["buffer_size"], snapshot["n_copies"], snapshot["layout"])
        if saved != mine:
            raise ValueError(
                f"The saved replay buffer holds {saved[0]} steps of {saved[1]} copies for {saved[2].describe()}; this "
                f"one holds {mine[0]} steps of {mine[1]} copies for {mine[2].describe()}."
            )
        for name in self.array_names:
            saved_rows = snapshot["arrays"][name]
            self._write(getattr(self, name), slice(len(saved_rows)), saved_rows)
        self.pos, self.full = snapshot["pos"], snapshot["full"]

    def _stored_steps(self) -> tuple[np.ndarray, np.ndarray]:
        """
        :return: the (buffer position, copy) of every stored step, copy by copy, each copy's oldest first
        """
        if self.full:
            times = np.concatenate([np.arange(self.pos, self.buffer_size), np.arange(self.pos)])
        else:
            times = np.arange(self.pos)
        return np.tile(times, self.n_copies), np.repeat(np.arange(self.n_copies), len(times))

    def set_n_copies(self, n_copies: int) -> int:
        """
        Re-lay the stored transitions for ``n_copies`` env copies, with the same total capacity: each old copy's
        steps, in order, fill the new copies' columns one after the other. Every copy holds the same number of
        steps, so up to ``n_copies - 1`` of the oldest transitions (and any beyond the new capacity) are dropped.

        :param n_copies: the new number of env copies
        :return: the number of transitions dropped
        """
        if n_copies < 1:
            raise ValueError(f"n_copies must be at least 1, got {n_copies}.")
        positions, copies = self._stored_steps()
        capacity = max(self.buffer_size * self.n_copies // n_copies, 1)
        kept_per_copy = min(len(positions) // n_copies, capacity)
        stored, kept = len(positions), kept_per_copy * n_copies
        positions, copies = positions[stored - kept :], copies[stored - kept :]
        for name in self.array_names:
            old = getattr(self, name)
            # (kept,) in copy-major order -> (n_copies, kept_per_copy) -> time-major columns
            moved = _to_numpy(old)[positions, copies].reshape(n_copies, kept_per_copy, *old.shape[2:]).swapaxes(0, 1)
            new = np.zeros((capacity, n_copies, *old.shape[2:]), dtype=_numpy_dtype(old))
            new[:kept_per_copy] = moved
            setattr(self, name, new)
        self._on_relayout(copies.reshape(n_copies, kept_per_copy).T)
        self.place_storage()
        self.buffer_size, self.n_copies = capacity, n_copies
        self.n_envs = n_copies * self.layout.n_agents
        self.pos, self.full = kept_per_copy % capacity, kept_per_copy == capacity
        return stored - kept

    def _on_relayout(self, old_copies: np.ndarray) -> None:
        """
        Called by :meth:`set_n_copies` once the arrays are re-laid.

        :param old_copies: (stored steps per new copy, n_copies) the old copy of each stored step
        """

    def _on_add(self, done: np.ndarray) -> None:
        """
        Called by :meth:`add` before it stores a step at :attr:`pos`.

        :param done: (n_copies * n_agents,) the step's episode ends
        """

    # (ignore: also takes the global states, which SB3's signature has no room for)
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
        n_copies, n_agents = self.n_copies, self.layout.n_agents
        pos = self.pos
        self._on_add(done)
        write = self._write
        write(self.observations, pos, np.asarray(obs).reshape(n_copies, n_agents, -1))
        write(self.next_observations, pos, np.asarray(next_obs).reshape(n_copies, n_agents, -1))
        write(self.actions, pos, np.asarray(action).reshape(n_copies, n_agents, -1))
        write(self.rewards, pos, np.asarray(reward).reshape(n_copies, n_agents))
        write(self.dones, pos, np.asarray(done).reshape(n_copies, n_agents))
        if self.stores_states:
            write(self.states, pos, np.asarray(state))
            write(self.next_states, pos, np.asarray(next_state))
        if self.handle_timeout_termination:
            timeouts = np.array([info.get("TimeLimit.truncated", False) for info in infos])
            write(self.timeouts, pos, timeouts.reshape(n_copies, n_agents))
        self.pos += 1
        if self.pos == self.buffer_size:
            self.full = True
            self.pos = 0

    # (ignore: returns joint samples, not SB3's ReplayBufferSamples)
    def sample(self, batch_size: int, env: VecNormalize | None = None) -> MultiAgentReplayBufferSamples:  # type: ignore[override]
        """
        A minibatch of joint transitions, drawn uniformly (with replacement) from ``rng``.

        :param batch_size: number of transitions (at least 1)
        :param env: None, or the :class:`~sb3_marl.common.vec_normalize.MultiAgentVecNormalize` the transitions were
            collected with (SB3 passes its ``VecNormalize`` here): the stored raw observations, states (and windows)
            are normalised and the rewards scaled with its current statistics
        :return: the samples, agent-major
        """
        if env is not None and not isinstance(env, MultiAgentVecNormalize):
            raise TypeError(
                f"MultiAgentReplayBuffer.sample got env={type(env).__name__}; only a MultiAgentVecNormalize (per-agent "
                "statistics) normalises multi-agent samples. Pass it, or env=None."
            )
        if batch_size < 1:
            raise ValueError(f"batch_size must be at least 1, got {batch_size}.")
        if self.size() == 0:
            raise ValueError("The replay buffer is empty: store transitions before sampling.")
        upper = self.buffer_size if self.full else self.pos
        batch_inds = self.rng.integers(0, upper, size=batch_size)
        return self._get_samples(batch_inds, env)

    # (ignore: returns joint samples, not SB3's ReplayBufferSamples)
    def _get_samples(  # type: ignore[override]
        self, batch_inds: np.ndarray, env: VecNormalize | None = None
    ) -> MultiAgentReplayBufferSamples:
        """
        :param batch_inds: buffer positions; each is paired with a random env copy
        :param env: the normalisation, or None (see :meth:`sample`)
        :return: the samples
        """
        env_inds = self.rng.integers(0, self.n_copies, size=len(batch_inds))
        samples = self._gather(batch_inds, env_inds)
        normalizer = env if isinstance(env, MultiAgentVecNormalize) else None
        if normalizer is not None:
            samples = self._normalized(samples, normalizer)
        return samples if self.n_steps == 1 else self._n_step(samples, batch_inds, env_inds, normalizer)

    def _n_step(
        self,
        samples: MultiAgentReplayBufferSamples,
        batch_inds: np.ndarray,
        env_inds: np.ndarray,
        env: MultiAgentVecNormalize | None,
    ) -> MultiAgentReplayBufferSamples:
        """
        The n-step transitions that start at the samples (SB3's ``NStepReplayBuffer``, per agent): the rewards of up to
        ``n_steps`` steps of the same episode, discounted, the next observations, states, windows and termination of
        the last of them, and ``discounts`` = gamma ** (steps taken) for the bootstrap. An episode's end (terminated or
        truncated) ends the sum there, and so does the newest stored step, where the next one is not in the buffer
        yet (bootstrapped, as a truncation is).
        """
        n, batch = self.n_steps, len(batch_inds)
        rows = (batch_inds[:, None] + np.arange(n)) % self.buffer_size  # (batch, n)
        index = self._index(rows, env_inds[:, None])
        ends = _to_numpy(self.dones[index])[..., 0] > 0  # a copy's agents end their episode together
        ends |= rows == (self.pos - 1) % self.buffer_size  # the newest step: what follows it is not stored
        last = np.where(ends.any(axis=1), ends.argmax(axis=1), n - 1)  # (batch,) the last step summed
        rewards = th.as_tensor(self.rewards[index], device=self.device)  # (batch, n, n_agents)
        if env is not None:
            rewards = env.normalize_reward_tensor(rewards)
        weights = (self.gamma ** np.arange(n))[None] * (np.arange(n)[None] <= last[:, None])  # (batch, n)
        returns = (rewards * th.as_tensor(weights, dtype=rewards.dtype, device=self.device)[..., None]).sum(dim=1)
        end = self._gather(rows[np.arange(batch), last], env_inds)
        if env is not None:
            end = self._normalized(end, env)
        return samples._replace(
            next_observations=end.next_observations,
            next_states=end.next_states,
            dones=end.dones,
            rewards=returns.T.contiguous(),
            next_actor_inputs=end.next_actor_inputs,
            discounts=th.as_tensor(self.gamma ** (last + 1.0), dtype=th.float32, device=self.device),
        )

    def _normalized(
        self, samples: MultiAgentReplayBufferSamples, env: MultiAgentVecNormalize
    ) -> MultiAgentReplayBufferSamples:
        """The samples read with ``env``'s statistics: agent-major observations and windows, states, rewards."""
        # agent-major (n_agents, batch, [seq_len,] obs_dim): the statistics' (n_agents, obs_dim) broadcast per agent
        def observations(x: th.Tensor) -> th.Tensor:
            view = x.movedim(0, -2)  # (batch, [seq_len,] n_agents, obs_dim)
            return env.normalize_obs_tensor(view).movedim(-2, 0)

        obs, next_obs = observations(samples.observations), observations(samples.next_observations)
        if self.stores_states:
            states, next_states = env.normalize_state_tensor(samples.states), env.normalize_state_tensor(samples.next_states)
        else:  # the state is the joint observation: the agents' normalised observations
            index = th.as_tensor(self._state_index, device=obs.device)
            states = th.index_select(obs.transpose(0, 1).reshape(obs.shape[1], -1), 1, index)
            next_states = th.index_select(next_obs.transpose(0, 1).reshape(obs.shape[1], -1), 1, index)

        def windows(inputs: tuple[th.Tensor, ...], flat: th.Tensor) -> tuple[th.Tensor, ...]:
            if len(inputs) == 1:  # the current step only
                return (flat,)
            window, mask = inputs  # masked positions stay zero
            return (observations(window) * mask[None, :, :, None], mask)

        return samples._replace(
            observations=obs,
            next_observations=next_obs,
            states=states,
            next_states=next_states,
            rewards=env.normalize_reward_tensor(samples.rewards),
            actor_inputs=windows(samples.actor_inputs, obs),
            next_actor_inputs=windows(samples.next_actor_inputs, next_obs),
        )

    def _index(self, *index: np.ndarray) -> tuple[Any, ...]:
        """Indices into the stored arrays: as they are for numpy storage, on the device for device storage."""
        return tuple(th.as_tensor(i, device=self.device) for i in index) if self.device_storage else index

    def _agent_major(self, x: np.ndarray | th.Tensor) -> th.Tensor:
        """(batch, n_agents, ...) gathered from the store -> a contiguous (n_agents, batch, ...) tensor on the device."""
        if isinstance(x, np.ndarray):  # numpy's copy is the faster one on its own arrays
            return th.as_tensor(np.ascontiguousarray(np.swapaxes(x, 0, 1)), device=self.device)
        return x.transpose(0, 1).contiguous()

    def _gather(self, batch_inds: np.ndarray, env_inds: np.ndarray) -> MultiAgentReplayBufferSamples:
        """The joint transitions at these buffer positions and env copies, as agent-major tensors."""
        idx = self._index(batch_inds, env_inds)  # numpy or torch indexing, whichever the store is
        dones = self.dones[idx] * (1.0 - self.timeouts[idx])
        obs, next_obs = self.observations[idx], self.next_observations[idx]  # (batch, n_agents, obs_dim)
        if self.stores_states:
            states, next_states = self.states[idx], self.next_states[idx]
        else:
            batch, state_index = len(batch_inds), self._index(self._state_index)[0]
            if isinstance(obs, np.ndarray):
                states, next_states = obs.reshape(batch, -1)[:, state_index], next_obs.reshape(batch, -1)[:, state_index]
            else:  # index_select: torch's advanced indexing along dim 1 is slower on CPU
                states = th.index_select(obs.reshape(batch, -1), 1, state_index)
                next_states = th.index_select(next_obs.reshape(batch, -1), 1, state_index)
        observations, next_observations = self._agent_major(obs), self._agent_major(next_obs)
        actions = self._agent_major(self.actions[idx])
        if self.layout.discrete:
            sub_mask = th.as_tensor(self._sub_mask, device=self.device)
            actions = one_hot_actions(actions, self.layout.n_choices, sub_mask)
        return MultiAgentReplayBufferSamples(
            observations=observations,
            actions=actions,
            next_observations=next_observations,
            states=th.as_tensor(states, device=self.device),
            next_states=th.as_tensor(next_states, device=self.device),
            dones=self._agent_major(dones),
            rewards=self._agent_major(self.rewards[idx]),
            actor_inputs=(observations,),
            next_actor_inputs=(next_observations,),
        )


class SequenceReplayBuffer(MultiAgentReplayBuffer):
    """
    The joint replay buffer for sequence actors: each step is stored once, as in
    :class:`MultiAgentReplayBuffer`, and a sample also carries, for the observations and the next observations,
    the window of the ``seq_len`` steps that end at it, gathered at sample time (memory does not grow with
    ``seq_len``). Window positions before the episode's start, or older than the oldest step still stored (the
    buffer's write boundary), are masked out and zero; the next window is the window shifted by one step.

    :param seq_len: window length (1: the current step only)
    :param kwargs: see :class:`MultiAgentReplayBuffer`
    """

    array_names = (*MultiAgentReplayBuffer.array_names, "episode_starts")

    def __init__(self, *args: Any, seq_len: int = 5, **kwargs: Any):
        if seq_len < 1:
            raise ValueError(f"seq_len must be at least 1, got {seq_len}.")
        super().__init__(*args, **kwargs)
        self.seq_len = seq_len
        self.episode_starts = np.zeros((self.buffer_size, self.n_copies), dtype=bool)
        self._next_is_start = np.ones(self.n_copies, dtype=bool)

    def _on_relayout(self, old_copies: np.ndarray) -> None:
        # A window never reaches across the start of a new copy's column or a junction of two old copies' steps.
        if len(old_copies):
            self.episode_starts[0] = True
            self.episode_starts[1 : len(old_copies)] |= old_copies[1:] != old_copies[:-1]
        self._next_is_start = np.ones(old_copies.shape[1], dtype=bool)

    def filled_snapshot(self) -> dict[str, Any]:
        return {**super().filled_snapshot(), "next_is_start": self._next_is_start.copy()}

    def restore_filled_snapshot(self, snapshot: dict[str, Any]) -> None:
        super().restore_filled_snapshot(snapshot)
        self._next_is_start = snapshot["next_is_start"].copy()

    def reset_episodes(self) -> None:
        """The env was reset: the next step of every copy starts an episode."""
        self._next_is_start[:] = True

    def _on_add(self, done: np.ndarray) -> None:
        """Record where episodes start: at this step where the previous one ended a copy's episode."""
        self.episode_starts[self.pos] = self._next_is_start
        self._next_is_start = cast(np.ndarray, np.asarray(done).reshape(self.n_copies, -1).all(axis=1))  # 2-D in: an array out

    def window_mask(self, batch_inds: np.ndarray, env_inds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        :param batch_inds: (batch,) buffer positions of the current steps
        :param env_inds: (batch,) their env copies
        :return: the buffer positions of each window, (batch, seq_len) (oldest first, the current step last), and
            the mask, True where the position holds a step of the same episode
        """
        offsets = np.arange(-(self.seq_len - 1), 1)  # -(seq_len - 1) .. 0
        positions = (batch_inds[:, None] + offsets) % self.buffer_size
        # How long ago each position was written (0: the newest step); older than the stored size = overwritten.
        age = (self.pos - 1 - batch_inds) % self.buffer_size
        size = self.buffer_size if self.full else self.pos
        mask = (age[:, None] - offsets) < size
        # A position belongs to the current episode unless an episode starts after it, within the window.
        starts = self.episode_starts[positions, env_inds[:, None]]
        later_start = np.flip(np.cumsum(np.flip(starts[:, 1:], axis=1), axis=1), axis=1) > 0
        mask[:, :-1] &= ~later_start
        return positions, mask

    def _gather(self, batch_inds: np.ndarray, env_inds: np.ndarray) -> MultiAgentReplayBufferSamples:
        """The joint transitions at these positions and copies, with the actors' windows."""
        flat = super()._gather(batch_inds, env_inds)
        positions, in_episode = self.window_mask(batch_inds, env_inds)
        mask = th.as_tensor(in_episode, device=self.device)
        # (batch, seq_len, n_agents, obs_dim) as stored
        gathered = th.as_tensor(self.observations[self._index(positions, env_inds[:, None])], device=self.device)
        batch, _, n_agents, obs_dim = gathered.shape
        # agent-major (n_agents, batch, seq_len, obs_dim) and zero at masked positions, in one pass
        windows = gathered.new_empty(n_agents, batch, self.seq_len, obs_dim)
        th.mul(gathered.permute(2, 0, 1, 3), mask[None, :, :, None], out=windows)
        next_windows = th.empty_like(windows)  # the window shifted by one step, the next observation last
        next_windows[:, :, :-1] = windows[:, :, 1:]
        next_windows[:, :, -1] = flat.next_observations
        next_mask = th.cat([mask[:, 1:], mask.new_ones(batch, 1)], dim=1)
        return flat._replace(actor_inputs=(windows, mask), next_actor_inputs=(next_windows, next_mask))
