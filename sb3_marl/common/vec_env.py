"""The multi-agent VecEnv contract: PettingZoo parallel envs seen as one SB3 ``VecEnv``.

Slots are (copy, agent) pairs in SuperSuit's order, ``slot = copy * n_agents + agent``, so the arrays
``predict`` takes and ``step`` returns are the ones a SuperSuit user already has. On top of what
SuperSuit's ``pettingzoo_env_to_vec_env_v1`` gives, this adapter provides ``seed()``, time-limit
truncation (``TimeLimit.truncated`` in the infos: bootstrap through it), the global ``state()`` of each
copy, the agents' names and their true (unpadded) observation and action sizes."""

from collections.abc import Callable, Sequence
from typing import Any

import cloudpickle
import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pettingzoo import AECEnv, ParallelEnv
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices

from sb3_marl.common.agent_layout import AgentLayout
from sb3_marl.common.env_pickling import _dumps_as_is
from sb3_marl.common.vec_monitor import EpisodeMonitor, FiniteCheck

ParallelEnvFactory = Callable[[], ParallelEnv]


#: how an episode's return reduces the agents' returns (:class:`MultiAgentVecEnv`'s ``agent_reduction``)
AGENT_REDUCTIONS = ("sum", "mean")

#: SB3's ``VecEnvStepReturn`` (observations, rewards, dones, infos) with the observations always one array
MultiAgentStepReturn = tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]


class MultiAgentVecEnv(VecEnv):
    """
    Several copies of a PettingZoo ``ParallelEnv`` as one SB3 ``VecEnv`` with a slot per (copy, agent).

    Each copy resets automatically once all its agents are done; the last observation of the episode is in
    ``infos[slot]["terminal_observation"]`` and the last global state in ``infos[slot]["terminal_state"]``.
    ``infos[slot]["TimeLimit.truncated"]`` is true where the agent was cut off by the time limit rather than
    terminated. At the end of an episode every slot of the copy gets the Monitor-style
    ``infos[slot]["episode"] = {"r": team return, "l": length, "t": seconds, "agent_returns": {...}}``
    (the team return is the sum over agents, or their mean with ``agent_reduction="mean"``; ``t`` counts from the
    VecEnv's creation, as a ``Monitor``'s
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
    :param agent_reduction: how the episode return ``r`` (of the infos, the monitor file, ``rollout/ep_rew_mean``
        and :func:`sb3_marl.evaluate_policy`) reduces the agents' returns: ``"sum"`` (the team's total, the paper's
        scenarios) or ``"mean"`` (where every agent gets the team's reward, as in Multi-Agent MuJoCo, the mean is that
        reward's return, the scale its papers publish)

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
        agent_reduction: str = "sum",
    ):
        if agent_reduction not in AGENT_REDUCTIONS:
            raise ValueError(f"agent_reduction must be one of {AGENT_REDUCTIONS}, got {agent_reduction!r}.")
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
        self._actions: np.ndarray | None = None
        self.check_finite = check_finite
        self._finite_check = FiniteCheck(self.agents)
        #: steps of this VecEnv (of all copies at once), for the error messages
        self._n_steps = 0
        self.render_mode = getattr(first, "render_mode", None)
        env_id = str(getattr(first, "metadata", {}).get("name", type(first).__name__))
        self.monitor = EpisodeMonitor(self.agents, self.n_copies, agent_reduction, monitor_file, monitor_keep_rows, env_id)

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
        self.monitor.reset(copy)
        if self.check_finite:
            self._finite_check.check_returns(copy, self._obs[copy], self._states[copy], None, None, self._n_steps)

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
        if self.check_finite:
            try:
                self._finite_check.check_actions(self._actions, self.monitor.lengths, self._n_steps)
            except ValueError:
                self._actions = None
                raise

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
            self.monitor.step(c, rewards[c])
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
            if not copy_done:
                self._states[c] = self._read_state(c)
                self._check_step(c, rewards[c])
                continue
            try:
                terminal_state = self._read_state(c)
            except Exception:  # an env whose state() fails once its episode is over (see the class docstring)
                terminal_state = self._states[c].copy()
            self._states[c] = terminal_state
            self._check_step(c, rewards[c])
            episode = self.monitor.end_episode(c)
            for a, agent in enumerate(self.agents):
                slot_info = infos[c * n_agents + a]
                slot_info["terminal_observation"] = self._obs[c, a].copy()
                slot_info["terminal_state"] = terminal_state
                slot_info["TimeLimit.truncated"] = bool(trunc.get(agent, False) and not term.get(agent, False))
                slot_info["episode"] = episode
            dones[c] = True
            self._reset_copy(c)
        self._actions = None
        self._n_steps += 1
        return self._obs.reshape(self.num_envs, -1).copy(), rewards.ravel(), dones.ravel(), infos

    def _check_step(self, copy: int, rewards: np.ndarray) -> None:
        """The non-finite check of a copy's step: its observations, state and rewards (with ``check_finite``)."""
        if self.check_finite:
            self._finite_check.check_returns(
                copy, self._obs[copy], self._states[copy], rewards, int(self.monitor.lengths[copy]), self._n_steps
            )

    @property
    def agent_reduction(self) -> str:
        """How the episode return reduces the agents' returns (the constructor's ``agent_reduction``)."""
        return self.monitor.agent_reduction

    #: what :meth:`snapshot` holds besides the env copies and the monitor: everything a step reads or writes
    _SNAPSHOT_FIELDS = ("_obs", "_states", "_copy_seeds", "_seeds", "_options")

    def snapshot(self) -> bytes:
        """
        Everything the next steps depend on, for a training checkpoint: each env copy as it is (its world, its step
        count, its random generators, a scripted prey's too), pickled, and the VecEnv's own arrays (the current
        observations and states, the running episode returns and lengths, the seeds of the next resets).

        :return: the snapshot, to pass to :meth:`restore_snapshot`
        """
        try:
            envs = [_dumps_as_is(env) for env in self.envs]
        except Exception as error:  # e.g. an open render window
            raise TypeError(
                f"The env copies cannot be pickled for a checkpoint ({error}); build them with render_mode=None or "
                "'rgb_array'."
            ) from error
        own = {name: getattr(self, name) for name in self._SNAPSHOT_FIELDS}
        return cloudpickle.dumps({"layout": self.layout, "envs": envs, "own": own, "monitor": self.monitor.snapshot()})

    def restore_snapshot(self, snapshot: bytes) -> None:
        """
        Continue from :meth:`snapshot` (of a VecEnv with the same agents, spaces and number of copies): the env
        copies are replaced by the saved ones. The monitor file, if any, is this VecEnv's own; its episode times go
        on from the saved run's.

        :param snapshot: what :meth:`snapshot` returned
        """
        saved = cloudpickle.loads(snapshot)
        if saved["layout"] != self.layout or len(saved["envs"]) != self.n_copies:
            raise ValueError(
                f"The env snapshot is of {len(saved['envs'])} copies with {saved['layout'].describe()}; this VecEnv "
                f"has {self.n_copies} copies with {self.layout.describe()}."
            )
        for env in self.envs:
            env.close()
        self.envs = [cloudpickle.loads(blob) for blob in saved["envs"]]
        for name, value in saved["own"].items():
            setattr(self, name, value)
        self.monitor.restore_snapshot(saved["monitor"])

    @property
    def monitor_rows(self) -> int:
        """Episodes written to the monitor file so far."""
        return self.monitor.rows

    def get_state(self) -> np.ndarray:
        """
        :return: the current global state of every copy, shaped (n_copies, state_dim)
        """
        return self._states.copy()

    def close(self) -> None:
        for env in self.envs:
            env.close()
        self.monitor.close()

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
        if attr_name == "render_mode":  # SB3's VecEnv reads it at creation; PettingZoo envs need not define it
            return [getattr(self.envs[c], attr_name, None) for c in self._copies(indices)]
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
