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
    """

    metadata = {"name": "toy_v0", "render_modes": []}

    def __init__(self, n_agents=2, max_steps=10, obs_space=None, leave_at=None, terminate_at=None):
        self.possible_agents = [f"agent_{i}" for i in range(n_agents)]
        self._obs_space = obs_space or spaces.Box(-10.0, 10.0, (2,), np.float32)
        self.max_steps, self.leave_at, self.terminate_at = max_steps, leave_at, terminate_at
        self.render_mode = None

    @functools.cache  # noqa: B019 (PettingZoo's idiom)
    def observation_space(self, agent):
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent):
        return spaces.Box(-1.0, 1.0, (1,), np.float32)

    def _obs(self):
        if isinstance(self._obs_space, spaces.Box):
            return {a: np.array([self.pos[i], self.t], np.float32) for i, a in enumerate(self.agents)}
        return {a: self._obs_space.sample() for a in self.agents}

    def reset(self, seed=None, options=None):
        self.rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self.pos = self.rng.uniform(-1, 1, len(self.agents))
        self.t = 0
        return self._obs(), {a: {} for a in self.agents}

    def step(self, actions):
        self.t += 1
        for i, a in enumerate(self.agents):
            self.pos[i] += 0.1 * float(np.asarray(actions[a]).ravel()[0])
        rewards = {a: -abs(self.pos[i]) for i, a in enumerate(self.agents)}
        obs = self._obs()
        terminated = self.terminate_at is not None and self.t >= self.terminate_at
        truncs = dict.fromkeys(self.agents, self.t >= self.max_steps)
        terms = dict.fromkeys(self.agents, terminated)
        if self.leave_at is not None and self.t == self.leave_at:
            terms[self.agents[0]] = True
        infos = {a: {} for a in self.agents}
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        return obs, rewards, terms, truncs, infos

    def state(self):
        return np.concatenate([self.pos, [self.t]]).astype(np.float32)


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
