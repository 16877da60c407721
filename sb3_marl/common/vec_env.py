"""The multi-agent VecEnv contract: PettingZoo parallel envs seen as one SB3 ``VecEnv``.

Slots are (copy, agent) pairs in SuperSuit's order, ``slot = copy * n_agents + agent``, so the arrays
``predict`` takes and ``step`` returns are the ones a SuperSuit user already has. On top of what
SuperSuit's ``pettingzoo_env_to_vec_env_v1`` gives, this adapter provides ``seed()``, time-limit
truncation (``TimeLimit.truncated`` in the infos: bootstrap through it), the global ``state()`` of each
copy, the agents' names and their true (unpadded) observation and action sizes.
"""

import copyreg
import io
import os
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NoReturn

import cloudpickle
import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import AECEnv, ParallelEnv
from stable_baselines3.common.monitor import ResultsWriter
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices

ParallelEnvFactory = Callable[[], ParallelEnv]
#: SB3's ``VecEnvStepReturn`` (observations, rewards, dones, infos) with the observations always one array
MultiAgentStepReturn = tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]


@dataclass(frozen=True)
class AgentLayout:
    """
    What the networks and the buffer need to know about the agents of an env.
    Plain tuples only, so that it pickles with the model and compares with ``==``.

    :param agents: agent names, in the env's ``possible_agents`` order
    :param obs_dims: true observation size of each agent (observations are zero-padded to the largest)
    :param act_dims: true action size of each agent (actions are padded to the largest): a Box's size, or the number of
        sub-actions of a discrete action (1 for ``Discrete``, ``len(nvec)`` for ``MultiDiscrete``)
    :param act_low: lower action bound of each agent, one tuple of ``act_dims[a]`` floats per agent (discrete: the
        smallest action of each sub-action, gymnasium's ``start``)
    :param act_high: upper action bound of each agent (discrete: the largest action of each sub-action)
    :param state_dim: size of the global state
    :param has_state: whether the state is the env's ``state()``, stored beside the observations; False where the
        env has none, or its ``state()`` is exactly the joint observation (the concatenated true observations, in
        agent order), which the buffer then rebuilds from the stored observations instead of storing it twice
    :param act_nvec: for discrete actions, the number of choices of each sub-action of each agent (``Discrete(n)``:
        ``(n,)``); empty for Box actions. The networks read a discrete action as one-hot blocks of
        :attr:`n_choices` entries per sub-action (:attr:`act_width` in all)
    :param act_scalar: for discrete actions, whether each agent's space is ``Discrete`` (the env takes an int)
        rather than ``MultiDiscrete`` (an array)
    """

    agents: tuple[str, ...]
    obs_dims: tuple[int, ...]
    act_dims: tuple[int, ...]
    act_low: tuple[tuple[float, ...], ...]
    act_high: tuple[tuple[float, ...], ...]
    state_dim: int
    has_state: bool
    act_nvec: tuple[tuple[int, ...], ...] = ()
    act_scalar: tuple[bool, ...] = ()

    @property
    def n_agents(self) -> int:
        return len(self.agents)

    @property
    def discrete(self) -> bool:
        """Whether the agents' actions are discrete (``Discrete`` or ``MultiDiscrete``)."""
        return bool(self.act_nvec)

    @property
    def n_choices(self) -> int:
        """The one-hot block size of a discrete sub-action: the most choices of any (1 for Box actions)."""
        return max((n for nvec in self.act_nvec for n in nvec), default=1)

    @property
    def act_width(self) -> int:
        """The width of an action as the networks read it: the Box's size, or the one-hot blocks of discrete actions."""
        return self.max_act_dim * self.n_choices if self.discrete else self.max_act_dim

    @property
    def max_obs_dim(self) -> int:
        return max(self.obs_dims)

    @property
    def max_act_dim(self) -> int:
        return max(self.act_dims)

    def padded_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """
        :return: action bounds shaped (n_agents, max_act_dim); padded entries are [-1, 1]
        """
        low = -np.ones((self.n_agents, self.max_act_dim), dtype=np.float32)
        high = np.ones((self.n_agents, self.max_act_dim), dtype=np.float32)
        for a, (lo, hi) in enumerate(zip(self.act_low, self.act_high, strict=True)):
            low[a, : len(lo)] = lo
            high[a, : len(hi)] = hi
        return low, high

    def width_mask(self) -> np.ndarray:
        """
        The mask of the actions as the critics read them, ``act_width`` wide (:meth:`entry_mask` is the env's).

        :return: (n_agents, act_width) with 1 on each agent's real action entries (discrete: its real choices), 0 on
            padding
        """
        mask = np.zeros((self.n_agents, self.act_width), dtype=np.float32)
        for a, dim in enumerate(self.act_dims):
            if not self.discrete:
                mask[a, :dim] = 1.0
                continue
            for j, n in enumerate(self.act_nvec[a]):
                mask[a, j * self.n_choices : j * self.n_choices + n] = 1.0
        return mask

    def action_mask(self) -> np.ndarray:
        """Deprecated: :meth:`width_mask` (the name said neither which of the two masks it is)."""
        warnings.warn("AgentLayout.action_mask() is deprecated: width_mask() (act_width wide) or entry_mask() "
                      "(the env's max_act_dim entries).", DeprecationWarning, stacklevel=2)
        return self.width_mask()

    def entry_mask(self) -> np.ndarray:
        """
        The mask of the env's action entries, ``max_act_dim`` wide (:meth:`width_mask` is the critics').

        :return: (n_agents, max_act_dim) True on each agent's real entries of the env's actions (Box entries or
            discrete sub-actions), False on padding
        """
        return np.arange(self.max_act_dim) < np.asarray(self.act_dims)[:, None]

    def padded_nvec(self) -> np.ndarray:
        """
        :return: (n_agents, max_act_dim) the choices of each discrete sub-action; 1 on padded sub-actions
        """
        nvec = np.ones((self.n_agents, self.max_act_dim), dtype=np.int64)
        for a, choices in enumerate(self.act_nvec):
            nvec[a, : len(choices)] = choices
        return nvec

    def describe(self) -> str:
        if self.discrete:
            actions = f"discrete actions {[list(n) for n in self.act_nvec]}"
        else:
            actions = f"action sizes {list(self.act_dims)}"
        return (
            f"{self.n_agents} agents {list(self.agents)}, observation sizes {list(self.obs_dims)}, "
            f"{actions}, state size {self.state_dim}"
        )

    def env_action(self, agent: int, row: np.ndarray) -> Any:
        """
        One agent's action as its env takes it.

        :param agent: the agent's index
        :param row: its padded action (``max_act_dim`` entries)
        :return: the Box action, the ``Discrete`` int, or the ``MultiDiscrete`` array
        """
        dim = self.act_dims[agent]
        if not self.discrete:
            return row[:dim]
        if self.act_scalar[agent]:
            return int(row[0])
        return row[:dim].astype(np.int64)

    @classmethod
    def from_env(cls, env: ParallelEnv, observations: dict[str, Any] | None = None) -> "AgentLayout":
        """
        Read the layout off a parallel env (reset it first: some envs build their spaces lazily).

        :param env: a PettingZoo parallel env, already reset
        :param observations: what its reset returned (to tell whether its state is the joint observation)
        :return: the layout
        """
        agents = tuple(env.possible_agents)
        obs_dims, act_dims, act_low, act_high = [], [], [], []
        act_nvec, act_scalar = [], []
        kinds = {agent: _action_kind(agent, env.action_space(agent)) for agent in agents}
        if len(set(kinds.values())) > 1:
            raise TypeError(
                f"The agents' actions mix Box and discrete spaces ({ {a: str(env.action_space(a)) for a in agents} }); "
                "all agents need continuous Box actions, or all discrete (Discrete / MultiDiscrete) ones."
            )
        for agent in agents:
            obs_dims.append(_obs_dim(agent, env.observation_space(agent)))
            act_space = env.action_space(agent)
            if kinds[agent] == "discrete":
                scalar = isinstance(act_space, spaces.Discrete)
                nvec = (int(act_space.n),) if scalar else tuple(int(n) for n in np.asarray(act_space.nvec).ravel())
                start = np.atleast_1d(np.asarray(act_space.start)).ravel()
                act_dims.append(len(nvec))
                act_low.append(tuple(float(x) for x in start))
                act_high.append(tuple(float(x + n - 1) for x, n in zip(start, nvec, strict=True)))
                act_nvec.append(nvec)
                act_scalar.append(scalar)
                continue
            if len(act_space.shape) != 1:
                raise TypeError(
                    f"Agent {agent!r} has action shape {act_space.shape}; 1-D Box spaces are needed. Flatten them "
                    "first (e.g. `supersuit.flatten_v0`)."
                )
            if not (np.all(np.isfinite(act_space.low)) and np.all(np.isfinite(act_space.high))):
                raise ValueError(f"Agent {agent!r} has unbounded actions {act_space}; finite bounds are needed.")
            act_dims.append(int(act_space.shape[0]))
            act_low.append(tuple(float(x) for x in act_space.low))
            act_high.append(tuple(float(x) for x in act_space.high))
        state = _env_state(env)
        has_state = state is not None and not _state_is_joint_observation(env, state, observations)
        state_dim = int(np.prod(state.shape)) if state is not None else int(sum(obs_dims))
        return cls(
            agents,
            tuple(obs_dims),
            tuple(act_dims),
            tuple(act_low),
            tuple(act_high),
            state_dim,
            has_state,
            tuple(act_nvec),
            tuple(act_scalar),
        )

    def vec_action_space(self) -> spaces.Space:
        """
        The VecEnv's action space, which holds every agent's (padded) action: a Box over all agents' bounds,
        ``Discrete`` of the most choices where every agent's space is ``Discrete``, else ``MultiDiscrete``.
        """
        low, high = self.padded_bounds()
        if not self.discrete:
            return spaces.Box(low=low.min(axis=0), high=high.max(axis=0), dtype=np.float32)
        # over the real sub-actions only: a padded one has no choices of its own (its bounds are placeholders)
        real = self.entry_mask()
        start = np.where(real, low, np.inf).min(axis=0).astype(np.int64)
        nvec = np.where(real, high, -np.inf).max(axis=0).astype(np.int64) - start + 1
        if all(self.act_scalar):
            return spaces.Discrete(int(nvec[0]), start=int(start[0]))
        return spaces.MultiDiscrete(nvec, start=start)


def _action_kind(agent: str, space: spaces.Space) -> str:
    """``"box"`` or ``"discrete"``; a clear error for any other action space."""
    if isinstance(space, spaces.Box):
        return "box"
    if isinstance(space, spaces.Discrete) or (isinstance(space, spaces.MultiDiscrete) and np.asarray(space.nvec).ndim == 1):
        return "discrete"
    raise TypeError(
        f"Agent {agent!r} has action space {space}; these algorithms take Box, Discrete or 1-D MultiDiscrete actions."
    )


def _obs_dim(agent: str, space: spaces.Space) -> int:
    """The size of a flat Box observation; a clear error for any other observation space."""
    if not isinstance(space, spaces.Box):
        raise TypeError(
            f"Agent {agent!r} has observation space {space}; a flat Box is needed (Dict and Tuple "
            "observations are not supported). Flatten it first, e.g. with "
            "`supersuit.flatten_v0` or `gymnasium.spaces.flatten`."
        )
    if len(space.shape) != 1:
        raise TypeError(
            f"Agent {agent!r} has observation shape {space.shape}; 1-D Box spaces are needed. Flatten them first "
            "(e.g. `supersuit.flatten_v0`)."
        )
    return int(space.shape[0])


def _state_is_joint_observation(env: ParallelEnv, state: np.ndarray, observations: dict[str, Any] | None) -> bool:
    """
    Whether ``env.state()`` is exactly the concatenation of the agents' observations: as the env declares it
    (``state_is_joint_observation``, e.g. the paper's scenarios), or, for mpe2's envs (whose ``state()`` is built so),
    as the first observations show.
    """
    unwrapped = getattr(env, "unwrapped", env)
    declared = getattr(unwrapped, "state_is_joint_observation", None)
    if declared is not None:
        return bool(declared)
    if not type(unwrapped).__module__.startswith("mpe2") or observations is None:
        return False
    joint = [np.asarray(observations[agent], dtype=np.float32).ravel() for agent in env.possible_agents]
    return bool(np.array_equal(np.concatenate(joint), state))


def _env_state(env: ParallelEnv) -> np.ndarray | None:
    """The env's global ``state()``, or None where the env does not provide one."""
    try:
        return np.asarray(env.state(), dtype=np.float32).ravel()
    except (NotImplementedError, AttributeError):
        return None


class MultiAgentVecEnv(VecEnv):
    """
    Several copies of a PettingZoo ``ParallelEnv`` as one SB3 ``VecEnv`` with a slot per (copy, agent).

    Each copy resets automatically once all its agents are done; the last observation of the episode is in
    ``infos[slot]["terminal_observation"]`` and the last global state in ``infos[slot]["terminal_state"]``.
    ``infos[slot]["TimeLimit.truncated"]`` is true where the agent was cut off by the time limit rather than
    terminated. At the end of an episode every slot of the copy gets the Monitor-style
    ``infos[slot]["episode"] = {"r": team return, "l": length, "t": seconds, "agent_returns": {...}}``
    (the team return is the sum over agents; ``t`` counts from the VecEnv's creation, as a ``Monitor``'s
    does), so the algorithms' episode statistics read it as they read a ``Monitor``'s. Evaluate with
    :func:`sb3_marl.evaluate_policy` and :class:`~sb3_marl.common.callbacks.MultiAgentEvalCallback` (SB3's count
    an episode per slot).

    :param env_fns: one factory per copy, each returning a PettingZoo ``ParallelEnv``
    :param monitor_file: if given, every finished episode (of any copy) is written to this CSV in SB3's
        ``Monitor`` format (``r``, ``l``, ``t`` and one ``r_<agent>`` column per agent), so SB3's
        ``load_results`` and rl-zoo's ``plot_train`` read it; ``".monitor.csv"`` is appended unless present
    :param monitor_keep_rows: continue an existing monitor file (a resumed run): keep its first
        ``monitor_keep_rows`` episodes (those of the run up to its checkpoint), drop any later ones, and append
    :param check_finite: stop with a ``ValueError`` naming the env copy, the agent, the step and the field when an
        observation, a state or a reward is NaN or infinite, or an action sent to the env is (on by default: it
        costs 1-2.5% of an mpe2 env step, well under 1% of a training step; ``benchmarks/throughput.py --guard-cost``)

    An env whose ``state()`` fails at an episode's end (e.g. sisl's multiwalker once a walker's body is gone) gets
    the state before its last step as the terminal state: a terminated episode does not bootstrap from it, and the
    env's own observations stay exact.
    """

    def __init__(
        self,
        env_fns: Sequence[ParallelEnvFactory],
        monitor_file: str | None = None,
        monitor_keep_rows: int | None = None,
        check_finite: bool = True,
    ):
        if len(env_fns) == 0:
            raise ValueError("MultiAgentVecEnv needs at least one env copy, got an empty list.")
        self.envs: list[ParallelEnv] = [_check_parallel_env(fn()) for fn in env_fns]
        first = self.envs[0]
        self.layout = AgentLayout.from_env(first, first.reset()[0])
        for i, env in enumerate(self.envs[1:], start=1):
            other = AgentLayout.from_env(env, env.reset()[0])
            if other != self.layout:
                raise ValueError(f"Env copy {i} has {other.describe()}, but copy 0 has {self.layout.describe()}.")
        lay = self.layout
        self.n_copies = len(self.envs)
        self.n_agents = lay.n_agents
        self.agents = lay.agents
        observation_space = _padded_obs_space(first, lay)
        super().__init__(self.n_copies * self.n_agents, observation_space, lay.vec_action_space())
        self._copy_seeds: list[int | None] = [None] * self.n_copies
        self._obs = np.zeros((self.n_copies, self.n_agents, lay.max_obs_dim), dtype=np.float32)
        self._states = np.zeros((self.n_copies, lay.state_dim), dtype=np.float32)
        self._ep_returns = np.zeros((self.n_copies, self.n_agents), dtype=np.float64)
        self._ep_lengths = np.zeros(self.n_copies, dtype=np.int64)
        self._t_start = time.time()
        self._actions: np.ndarray | None = None
        self.check_finite = check_finite
        #: steps of this VecEnv (of all copies at once), for the error messages
        self._n_steps = 0
        self.render_mode = getattr(first, "render_mode", None)
        self._results_writer: ResultsWriter | None = None
        #: episodes written to the monitor file
        self._monitor_rows = 0
        if monitor_file is not None:
            env_id = str(getattr(first, "metadata", {}).get("name", type(first).__name__))
            header: dict[str, float | str] = {"t_start": self._t_start, "env_id": env_id}
            extra_keys = tuple(f"r_{agent}" for agent in self.agents)
            append = monitor_keep_rows is not None
            if monitor_keep_rows is not None:
                self._monitor_rows = _truncate_monitor(monitor_file, monitor_keep_rows)
            self._results_writer = ResultsWriter(
                monitor_file, header=header, extra_keys=extra_keys, override_existing=not append
            )

    # --- helpers -------------------------------------------------------------------------------------
    def _write_obs(self, copy: int, obs: dict[str, np.ndarray]) -> None:
        for a, agent in enumerate(self.agents):
            if agent in obs:  # an env may omit agents in its last step: keep their previous observation
                value = np.asarray(obs[agent], dtype=np.float32).ravel()
                self._obs[copy, a, : value.shape[0]] = value

    def _read_state(self, copy: int) -> np.ndarray:
        if self.layout.has_state:
            return np.asarray(self.envs[copy].state(), dtype=np.float32).ravel()
        lay = self.layout
        return np.concatenate([self._obs[copy, a, : lay.obs_dims[a]] for a in range(self.n_agents)])

    def _reset_copy(self, copy: int) -> None:
        seed = self._copy_seeds[copy]
        obs, _ = self.envs[copy].reset(seed=seed, options=self._options[copy * self.n_agents] or None)
        self._write_obs(copy, obs)
        self._states[copy] = self._read_state(copy)
        self._ep_returns[copy] = 0.0
        self._ep_lengths[copy] = 0
        if self.check_finite:
            self._check_finite(copy, "reset")

    # --- VecEnv API ----------------------------------------------------------------------------------
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """
        Seed each copy at its next reset with ``seed + copy``; the agents of one copy share its seed.

        :param seed: the base seed (random if None)
        :return: the seed of each slot
        """
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
        self._copy_seeds = [seed + c for c in range(self.n_copies)]
        for c, env in enumerate(self.envs):
            for a, agent in enumerate(self.agents):
                env.action_space(agent).seed(seed + c * self.n_agents + a)
        self._seeds = [self._copy_seeds[slot // self.n_agents] for slot in range(self.num_envs)]
        return self._seeds

    def reset(self) -> np.ndarray:
        for copy in range(self.n_copies):
            self._reset_copy(copy)
        self._copy_seeds = [None] * self.n_copies
        self._reset_seeds()
        self._reset_options()
        return self._obs.reshape(self.num_envs, -1).copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.n_copies, self.n_agents, -1)
        if self.check_finite and not np.isfinite(self._actions).all():
            copy, agent = (int(i) for i in np.argwhere(~np.isfinite(self._actions))[0][:2])
            self._actions = None
            raise ValueError(
                f"Env copy {copy}, agent {self.agents[agent]!r}, step {self._ep_lengths[copy] + 1} of its episode "
                f"(step {self._n_steps + 1} of this VecEnv): the action sent to the env is not finite. A policy that "
                "outputs NaN has diverged (see the losses; a lower learning rate usually helps)."
            )

    def _check_finite(self, copy: int, when: str, rewards: np.ndarray | None = None) -> None:
        """Raise a ``ValueError`` naming the first non-finite observation, reward or state of ``copy``."""
        fields = {"observation": self._obs[copy], "reward": rewards}
        for field, values in fields.items():
            if values is not None and not np.isfinite(values).all():
                agent = int(np.argwhere(~np.isfinite(values))[0][0])
                self._non_finite(copy, when, f"{field} for agent {self.agents[agent]!r}", values[agent])
        if not np.isfinite(self._states[copy]).all():
            self._non_finite(copy, when, "global state", self._states[copy])

    def _non_finite(self, copy: int, when: str, field: str, values: np.ndarray) -> NoReturn:
        step = "at reset" if when == "reset" else f"at step {self._ep_lengths[copy]} of its episode"
        raise ValueError(
            f"Env copy {copy} returned a non-finite {field} {step} (step {self._n_steps + 1} of this VecEnv): "
            f"{values}. The env is at fault; make_vec_env(..., check_finite=False) turns this check off."
        )

    def step(self, actions: np.ndarray) -> MultiAgentStepReturn:
        # VecEnv.step, typed with this VecEnv's return (SB3's allows dict and tuple observations)
        self.step_async(actions)
        return self.step_wait()

    def step_wait(self) -> MultiAgentStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called before step_async().")
        n_agents, lay = self.n_agents, self.layout
        rewards = np.zeros((self.n_copies, n_agents), dtype=np.float32)
        dones = np.zeros((self.n_copies, n_agents), dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for c, env in enumerate(self.envs):
            acts = {agent: lay.env_action(a, self._actions[c, a]) for a, agent in enumerate(self.agents)}
            obs, rew, term, trunc, info = env.step(acts)
            for a, agent in enumerate(self.agents):
                rewards[c, a] = rew.get(agent, 0.0)
                infos[c * n_agents + a].update(info.get(agent, {}))
            self._ep_returns[c] += rewards[c]
            self._ep_lengths[c] += 1
            finished = [agent for agent in self.agents if term.get(agent, False) or trunc.get(agent, False)]
            copy_done = len(finished) == n_agents or not env.agents
            if not copy_done and len(env.agents) != n_agents:
                gone = sorted(set(self.agents) - set(env.agents))
                raise ValueError(
                    f"Agents {gone} left the episode while others go on; the joint transitions these algorithms "
                    "learn from need every agent at every step. Wrap the env with SuperSuit's `black_death_v3` "
                    "so finished agents stay with zero observations and rewards."
                )
            self._write_obs(c, obs)
            if copy_done:
                try:
                    terminal_state = self._read_state(c)
                except Exception:  # an env whose state() fails once its episode is over (see the class docstring)
                    terminal_state = self._states[c].copy()
                if self.check_finite:
                    self._states[c] = terminal_state
                    self._check_finite(c, "step", rewards[c])
                episode: dict[str, Any] = {
                    "r": float(self._ep_returns[c].sum()),
                    "l": int(self._ep_lengths[c]),
                    "t": round(time.time() - self._t_start, 6),
                    "agent_returns": {agent: float(self._ep_returns[c, a]) for a, agent in enumerate(self.agents)},
                }
                if self._results_writer is not None:
                    agent_columns = {f"r_{agent}": value for agent, value in episode["agent_returns"].items()}
                    self._results_writer.write_row({"r": episode["r"], "l": episode["l"], "t": episode["t"], **agent_columns})
                    self._monitor_rows += 1
                for a, agent in enumerate(self.agents):
                    slot_info = infos[c * n_agents + a]
                    slot_info["terminal_observation"] = self._obs[c, a].copy()
                    slot_info["terminal_state"] = terminal_state
                    slot_info["TimeLimit.truncated"] = bool(trunc.get(agent, False) and not term.get(agent, False))
                    slot_info["episode"] = episode
                dones[c] = True
                self._reset_copy(c)
            else:
                self._states[c] = self._read_state(c)
                if self.check_finite:
                    self._check_finite(c, "step", rewards[c])
        self._actions = None
        self._n_steps += 1
        return self._obs.reshape(self.num_envs, -1).copy(), rewards.ravel(), dones.ravel(), infos

    #: what :meth:`run_state` holds besides the env copies: everything a step reads or writes
    _RUN_STATE = ("_obs", "_states", "_ep_returns", "_ep_lengths", "_copy_seeds", "_seeds", "_options", "_monitor_rows")

    def run_state(self) -> bytes:
        """
        Everything the next steps depend on, for a training checkpoint: each env copy as it is (its world, its step
        count, its random generators, a scripted prey's too), pickled, and the VecEnv's own arrays (the current
        observations and states, the running episode returns and lengths, the seeds of the next resets).

        :return: the state, to pass to :meth:`set_run_state`
        """
        try:
            envs = [_dumps_as_is(env) for env in self.envs]
        except Exception as error:  # e.g. an open render window
            raise TypeError(
                f"The env copies cannot be pickled for a checkpoint ({error}); build them with render_mode=None or "
                "'rgb_array'."
            ) from error
        own = {name: getattr(self, name) for name in self._RUN_STATE}
        return cloudpickle.dumps({"layout": self.layout, "envs": envs, "own": own, "elapsed": time.time() - self._t_start})

    def set_run_state(self, state: bytes) -> None:
        """
        Continue from :meth:`run_state` (of a VecEnv with the same agents, spaces and number of copies): the env
        copies are replaced by the saved ones. The monitor file, if any, is this VecEnv's own; its episode times go
        on from the saved run's.

        :param state: what :meth:`run_state` returned
        """
        saved = cloudpickle.loads(state)
        if saved["layout"] != self.layout or len(saved["envs"]) != self.n_copies:
            raise ValueError(
                f"The saved env state is of {len(saved['envs'])} copies with {saved['layout'].describe()}; this VecEnv "
                f"has {self.n_copies} copies with {self.layout.describe()}."
            )
        for env in self.envs:
            env.close()
        self.envs = [cloudpickle.loads(blob) for blob in saved["envs"]]
        for name, value in saved["own"].items():
            setattr(self, name, value)
        self._t_start = time.time() - saved["elapsed"]

    @property
    def monitor_rows(self) -> int:
        """Episodes written to the monitor file so far."""
        return self._monitor_rows

    def get_state(self) -> np.ndarray:
        """
        :return: the current global state of every copy, shaped (n_copies, state_dim)
        """
        return self._states.copy()

    def close(self) -> None:
        for env in self.envs:
            env.close()
        if self._results_writer is not None:
            self._results_writer.close()
            self._results_writer = None

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [env.render() for env in self.envs]

    def render(self, mode: str | None = None) -> np.ndarray | None:
        """
        Render the first copy.

        :param mode: None, or the env's own ``render_mode`` (PettingZoo envs fix it at construction)
        :return: the frame for ``"rgb_array"``, else None
        """
        if mode is not None and mode != self.render_mode:
            raise ValueError(
                f"render(mode={mode!r}): PettingZoo envs fix their render mode at construction, and this one's is "
                f"{self.render_mode!r}. Build the env with render_mode={mode!r} instead."
            )
        return self.envs[0].render()

    def _copies(self, indices: VecEnvIndices) -> list[int]:
        return [slot // self.n_agents for slot in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.envs[c], attr_name) for c in self._copies(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for c in sorted(set(self._copies(indices))):
            setattr(self.envs[c], attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return [getattr(self.envs[c], method_name)(*method_args, **method_kwargs) for c in self._copies(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """
        Whether each slot's env copy is wrapped by ``wrapper_class`` (a PettingZoo wrapper: the copies are
        PettingZoo envs, so a gymnasium wrapper such as SB3's ``Monitor`` is never there; the VecEnv writes the
        Monitor's episode infos itself, see :class:`MultiAgentVecEnv`).

        :param wrapper_class: the wrapper class
        :param indices: the slots (None: all)
        :return: one answer per slot
        """
        return [_is_wrapped(self.envs[c], wrapper_class) for c in self._copies(indices)]


def _truncate_monitor(monitor_file: str, rows: int) -> int:
    """
    Keep the comment line, the column header and the first ``rows`` episodes of a monitor file.

    :param monitor_file: the file (``monitor.csv`` is appended as ``ResultsWriter`` does)
    :param rows: how many episodes to keep
    :return: the number kept
    """
    path = monitor_file if monitor_file.endswith("monitor.csv") else monitor_file + ".monitor.csv"
    if not os.path.isfile(path):
        raise FileNotFoundError(f"There is no monitor file {path} to continue.")
    with open(path, newline="\n") as file:
        lines = file.readlines()
    if len(lines) < 2 + rows:
        raise ValueError(f"{path} holds {len(lines) - 2} episodes, fewer than the {rows} the checkpoint has written.")
    with open(path, "w", newline="\n") as file:
        file.writelines(lines[: 2 + rows])
    return rows


def _set_dict(obj: Any, state: dict[str, Any]) -> None:
    obj.__dict__.update(state)


def _new_surface(size: tuple[int, int]) -> Any:
    import pygame

    return pygame.Surface(size)


def _new_font(path: str, size: float) -> Any:
    import pygame.freetype

    pygame.freetype.init()
    return pygame.freetype.Font(path, size)


class _AsIsPickler(cloudpickle.Pickler):
    """
    Pickles objects with their attributes as they are. gymnasium's ``EzPickle`` (mpe2's envs and PettingZoo's
    wrappers use it) pickles only the constructor's arguments, so an unpickled env would be a new one, reset.
    """

    def reducer_override(self, obj: Any) -> Any:
        # mpe2's envs keep a drawing surface and a font even without rendering: rebuilt from their sizes and file
        if type(obj).__module__.startswith("pygame") and type(obj).__name__ == "Surface":
            return _new_surface, (obj.get_size(),)
        if type(obj).__module__.startswith("pygame") and type(obj).__name__ == "Font":
            return _new_font, (obj.path, obj.size)
        if isinstance(obj, EzPickle) and not isinstance(obj, type):
            return copyreg.__newobj__, (type(obj),), obj.__dict__, None, None, _set_dict  # type: ignore[attr-defined]
        return super().reducer_override(obj)


def _dumps_as_is(obj: Any) -> bytes:
    file = io.BytesIO()
    _AsIsPickler(file).dump(obj)
    return file.getvalue()


def _is_wrapped(env: Any, wrapper_class: type) -> bool:
    """Whether ``wrapper_class`` is among the wrappers of ``env`` (PettingZoo's wrappers keep the inner env in ``env``)."""
    while env is not None:
        if isinstance(env, wrapper_class):
            return True
        env = getattr(env, "env", None)
    return False


def _padded_obs_space(env: ParallelEnv, layout: AgentLayout) -> spaces.Box:
    low = np.full(layout.max_obs_dim, np.inf, dtype=np.float32)
    high = np.full(layout.max_obs_dim, -np.inf, dtype=np.float32)
    for agent, dim in zip(layout.agents, layout.obs_dims, strict=True):
        space = env.observation_space(agent)
        low[:dim] = np.minimum(low[:dim], space.low)
        high[:dim] = np.maximum(high[:dim], space.high)
    # Padding entries are always zero.
    low[np.isposinf(low)] = 0.0
    high[np.isneginf(high)] = 0.0
    return spaces.Box(low=low, high=high, dtype=np.float32)


def _check_parallel_env(env: Any) -> ParallelEnv:
    """Raise a clear error for anything that is not a PettingZoo parallel env."""
    if isinstance(env, AECEnv):
        raise TypeError(
            f"Got an AEC env ({type(env).__name__}); a PettingZoo ParallelEnv is needed. Use the module's "
            "`parallel_env(...)` (e.g. `simple_spread_v4.parallel_env(continuous_actions=True)`) or convert with "
            "`pettingzoo.utils.conversions.aec_to_parallel(env)`."
        )
    if isinstance(env, gym.Env):
        raise TypeError(
            f"Got a single-agent gymnasium env ({type(env).__name__}); these algorithms need a multi-agent "
            "PettingZoo ParallelEnv. For a single agent, use Stable-Baselines3's TD3 or DDPG."
        )
    if not (hasattr(env, "possible_agents") and hasattr(env, "step") and hasattr(env, "observation_space")):
        raise TypeError(
            f"Got {type(env).__name__}; a PettingZoo ParallelEnv (with `possible_agents`, `reset`, `step`, "
            "`observation_space(agent)`, `action_space(agent)`) is needed."
        )
    return env


def _supersuit_parallel_envs(venv: Any) -> list[ParallelEnv] | None:
    """
    The parallel envs inside a vec env built with SuperSuit's ``pettingzoo_env_to_vec_env_v1`` (and optionally
    ``concat_vec_envs_v1(..., base_class="stable_baselines3")``), or None if ``venv`` is not one.
    """
    if hasattr(venv, "possible_agents"):
        return None  # a SuperSuit wrapper of a ParallelEnv (e.g. `black_death_v3(env)`) is a ParallelEnv itself
    inner = venv
    if type(inner).__module__.startswith("supersuit") and type(inner).__name__ == "SB3VecEnvWrapper":
        inner = inner.venv
    module = type(inner).__module__
    if not module.startswith("supersuit"):
        return None
    if hasattr(inner, "par_env"):  # a single MarkovVectorEnv
        return [inner.par_env]
    if hasattr(inner, "vec_envs"):  # ConcatVecEnv of MarkovVectorEnvs
        envs = []
        for sub in inner.vec_envs:
            if not hasattr(sub, "par_env"):
                raise TypeError(
                    f"The SuperSuit vec env holds a {type(sub).__name__}, not an env made by "
                    "`pettingzoo_env_to_vec_env_v1`; pass the PettingZoo ParallelEnv itself instead."
                )
            envs.append(sub.par_env)
        return envs
    raise TypeError(
        f"Got SuperSuit's {type(inner).__name__} (multiprocess vec envs: `num_cpus` > 1); its env copies live in "
        "other processes and their global state cannot be read. Use `num_cpus=0` or pass the ParallelEnv itself, "
        "e.g. `sb3_marl.envs.make_vec_env(env, n_copies=4)`."
    )


def _returning(env: ParallelEnv) -> ParallelEnvFactory:
    """A factory that returns ``env`` itself."""
    return lambda: env


def to_multiagent_vec_env(
    env: Any,
    n_copies: int = 1,
    seed: int | None = None,
    monitor_file: str | None = None,
    monitor_keep_rows: int | None = None,
    check_finite: bool = True,
) -> MultiAgentVecEnv:
    """
    Turn what a user passes as an env into a :class:`MultiAgentVecEnv`.

    :param env: a PettingZoo ``ParallelEnv``, a factory returning one, a SuperSuit vec env of one
        (``concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(env), n, base_class="stable_baselines3")``),
        or a :class:`MultiAgentVecEnv` (returned as is)
    :param n_copies: number of env copies, for a ParallelEnv or a factory
    :param seed: if given, the copies are seeded ``seed, seed + 1, ...`` at their first reset. Without it, copies of
        one env object each draw a seed from the OS (copied, they would share the original's random stream)
    :param monitor_keep_rows: continue the monitor file after its first rows (see :class:`MultiAgentVecEnv`)
    :param check_finite: refuse non-finite observations, states, rewards and actions (see :class:`MultiAgentVecEnv`);
        a ready :class:`MultiAgentVecEnv` keeps its own setting
    :param monitor_file: write finished episodes to this CSV (see :class:`MultiAgentVecEnv`); not accepted
        with a ready :class:`MultiAgentVecEnv`
    :return: the vec env
    """
    if n_copies < 1:
        raise ValueError(f"n_copies (the number of env copies) must be at least 1, got {n_copies}.")
    if isinstance(env, VecEnvWrapper) and not type(env).__module__.startswith("supersuit"):
        raise TypeError(
            f"Got the VecEnv wrapper {type(env).__name__}; wrappers over the multi-agent VecEnv are not supported "
            "(they would treat each agent as an env). Pass the unwrapped env."
        )
    if isinstance(env, MultiAgentVecEnv):
        if monitor_file is not None:
            raise ValueError("monitor_file applies to a new VecEnv; got a ready MultiAgentVecEnv.")
        venv = env
    elif (par_envs := _supersuit_parallel_envs(env)) is not None:
        venv = MultiAgentVecEnv([_returning(e) for e in par_envs], monitor_file, monitor_keep_rows, check_finite)
    elif isinstance(env, VecEnv):
        raise TypeError(
            f"Got the single-agent VecEnv {type(env).__name__}; a PettingZoo ParallelEnv (or a SuperSuit vec env of "
            "one) is needed."
        )
    elif callable(env) and not hasattr(env, "possible_agents"):
        venv = MultiAgentVecEnv([env] * n_copies, monitor_file, monitor_keep_rows, check_finite)
    else:
        env = _check_parallel_env(env)
        copies = [env] + [cloudpickle.loads(cloudpickle.dumps(env)) for _ in range(n_copies - 1)]
        venv = MultiAgentVecEnv([_returning(e) for e in copies], monitor_file, monitor_keep_rows, check_finite)
        if seed is None and n_copies > 1:
            # The copies carry the original's random generator state: give each its own stream.
            seed = int(np.random.SeedSequence().generate_state(1)[0])
    if seed is not None:
        venv.seed(seed)
    return venv
