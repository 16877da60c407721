"""Small PettingZoo parallel envs for the tests."""

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv


class ToyEnv(ParallelEnv):
    """
    Each agent moves a point on a line towards 0; reward minus the distance. Options make it misbehave.

    :param n_agents: number of agents
    :param max_steps: episode length (truncation)
    :param obs_space: observation space of every agent (a Box by default)
    :param leave_at: step at which agent 0 terminates while the others go on (None: never)
    :param terminate_at: step at which every agent terminates (None: never, the episode is truncated)
    :param act_dims: action size of each agent (None: 1 for every agent); its length sets the number of agents.
        An agent moves by the mean of its action entries, each rescaled to [-1, 1] from its bounds
    :param act_bounds: ``(low, high)`` of each agent's actions (None: (-1, 1) for every agent)
    :param obs_dims: observation size of each agent, at least 2 (None: 2): ``[position, step, position, ...]``
    :param team_reward: every agent gets the team's reward (minus the mean distance) instead of its own
    :param bad_at: step at which agent 1's ``bad_field`` ("obs", "reward" or "state") becomes ``bad_value`` (None: never)
    :param bad_field: which field goes bad
    :param bad_value: the non-finite value (NaN by default)
    :param act_nvec: discrete actions instead of Box ones, one entry per agent (its length sets the number of agents):
        an int n for ``Discrete(n)``, a tuple for ``MultiDiscrete``, a discrete space itself (e.g. with a ``start``),
        or None for that agent's Box. The k-th smallest of n actions moves like the Box action ``2 k / (n - 1) - 1``

    Every step records the actions it received, ``{agent: array}``, in ``self.received_actions``.
    """

    metadata = {"name": "toy_v0", "render_modes": []}

    def __init__(
        self,
        n_agents=2,
        max_steps=10,
        obs_space=None,
        leave_at=None,
        terminate_at=None,
        act_dims=None,
        act_bounds=None,
        obs_dims=None,
        team_reward=False,
        bad_at=None,
        bad_field="obs",
        bad_value=np.nan,
        act_nvec=None,
    ):
        n_agents = len(act_dims) if act_dims is not None else len(act_nvec) if act_nvec is not None else n_agents
        self.act_nvec = tuple(act_nvec or (None,) * n_agents)
        self.possible_agents = [f"agent_{i}" for i in range(n_agents)]
        self.act_dims = tuple(act_dims or (1,) * n_agents)
        self.act_bounds = tuple(act_bounds or ((-1.0, 1.0),) * n_agents)
        self.obs_dims = tuple(obs_dims or (2,) * n_agents)
        assert len(self.act_dims) == len(self.act_bounds) == len(self.obs_dims) == n_agents and min(self.obs_dims) >= 2
        assert obs_space is None or obs_dims is None, "obs_space and obs_dims are alternatives"
        self._obs_space = obs_space
        self.max_steps, self.leave_at, self.terminate_at = max_steps, leave_at, terminate_at
        self.team_reward = team_reward
        self.bad_at, self.bad_field, self.bad_value = bad_at, bad_field, bad_value
        self.reward_type = "team" if team_reward else "individual"
        self.received_actions = []
        self.render_mode = None

    @functools.cache  # noqa: B019 (PettingZoo's idiom)
    def observation_space(self, agent):
        if self._obs_space is not None:
            return self._obs_space
        return spaces.Box(-10.0, 10.0, (self.obs_dims[self.possible_agents.index(agent)],), np.float32)

    @functools.cache  # noqa: B019
    def action_space(self, agent):
        i = self.possible_agents.index(agent)
        nvec = self.act_nvec[i]
        if isinstance(nvec, spaces.Space):
            return nvec
        if nvec is not None:
            return spaces.Discrete(nvec) if isinstance(nvec, int) else spaces.MultiDiscrete(list(nvec))
        low, high = self.act_bounds[i]
        return spaces.Box(low, high, (self.act_dims[i],), np.float32)

    def _obs(self):
        if self._obs_space is None or isinstance(self._obs_space, spaces.Box):
            return {
                a: np.array([self.pos[i], self.t] + [self.pos[i]] * (self.obs_dims[i] - 2), np.float32)
                for i, a in enumerate(self.agents)
            }
        return {a: self._obs_space.sample() for a in self.agents}

    def reset(self, seed=None, options=None):
        self.rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self.pos = self.rng.uniform(-1, 1, len(self.agents))
        self.t = 0
        return self._obs(), {a: {} for a in self.agents}

    def step(self, actions):
        self.received_actions.append({a: np.array(action, copy=True) for a, action in actions.items()})
        self.t += 1
        for i, a in enumerate(self.agents):
            low, high = self.act_bounds[i]
            if self.act_nvec[i] is not None:
                space = self.action_space(a)
                assert space.contains(actions[a]), f"{actions[a]!r} is not in {space}"
                n = np.asarray(space.n if isinstance(space, spaces.Discrete) else space.nvec, dtype=np.float64)
                low = np.asarray(space.start, dtype=np.float64)
                high = low + n - 1
            scaled = (np.asarray(actions[a], dtype=np.float64).ravel() - (low + high) / 2) / ((high - low) / 2)
            self.pos[i] += 0.1 * float(scaled.mean())
        rewards = {a: -abs(self.pos[i]) for i, a in enumerate(self.agents)}
        if self.team_reward:
            rewards = dict.fromkeys(self.agents, -float(np.abs(self.pos).mean()))
        obs = self._obs()
        if self.bad_at is not None and self.t == self.bad_at:
            if self.bad_field == "obs":
                obs[self.agents[1]][0] = self.bad_value
            elif self.bad_field == "reward":
                rewards[self.agents[1]] = self.bad_value
        terminated = self.terminate_at is not None and self.t >= self.terminate_at
        truncs = dict.fromkeys(self.agents, self.t >= self.max_steps)
        terms = dict.fromkeys(self.agents, terminated)
        if self.leave_at is not None and self.t == self.leave_at:
            terms[self.agents[0]] = True
        infos = {a: {} for a in self.agents}
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        return obs, rewards, terms, truncs, infos

    def state(self):
        state = np.concatenate([self.pos, [self.t]]).astype(np.float32)
        if self.bad_at is not None and self.t == self.bad_at and self.bad_field == "state":
            state[0] = self.bad_value
        return state


class CueEnv(ParallelEnv):
    """
    A memory task: each agent sees its cue (+1 or -1) only in the first step of an episode and is paid
    ``-|action - cue|`` at every step. The global state holds the cues, so a centralised critic can learn the
    task; a policy that reads only the current observation cannot do better than -1 per step after the first.

    :param n_agents: number of agents
    :param episode_len: steps per episode
    """

    metadata = {"name": "cue_v0", "render_modes": []}

    def __init__(self, n_agents=2, episode_len=4):
        self.possible_agents = [f"agent_{i}" for i in range(n_agents)]
        self.episode_len = episode_len
        self.render_mode = None

    @functools.cache  # noqa: B019
    def observation_space(self, agent):
        return spaces.Box(-1.0, 1.0, (2,), np.float32)

    @functools.cache  # noqa: B019
    def action_space(self, agent):
        return spaces.Box(-1.0, 1.0, (1,), np.float32)

    def _obs(self):
        visible = 1.0 if self.t == 0 else 0.0
        time_left = self.t / self.episode_len
        return {a: np.array([visible * self.cues[i], time_left], np.float32) for i, a in enumerate(self.agents)}

    def reset(self, seed=None, options=None):
        if seed is not None or not hasattr(self, "rng"):
            self.rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self.cues = self.rng.choice([-1.0, 1.0], size=len(self.agents))
        self.t = 0
        return self._obs(), {a: {} for a in self.agents}

    def step(self, actions):
        rewards = {a: -abs(float(np.asarray(actions[a]).ravel()[0]) - self.cues[i]) for i, a in enumerate(self.agents)}
        self.t += 1
        obs = self._obs()
        truncs = dict.fromkeys(self.agents, self.t >= self.episode_len)
        terms = dict.fromkeys(self.agents, False)
        infos = {a: {} for a in self.agents}
        if self.t >= self.episode_len:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def state(self):
        return np.array([*self.cues, self.t / self.episode_len], np.float32)
