"""Spread: N agents occupy N targets among obstacles (the paper's ``spread-3a``, ``-6a``, ``-9a``).

Targets and obstacles are placed at random at every reset; the team reward is minus the sum over targets
of the distance to the nearest agent, minus ``collision_penalty`` for every overlapping agent-agent pair
and every overlapping agent-obstacle pair (circles overlap when the distance of their centres is below the
sum of their radii).

Observation of each agent: ``[own velocity (2), own position (2), positions of the targets relative to the
agent (2 N), of the obstacles (2 M), of the other agents (2 (N - 1))]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from mpe2._mpe_utils.core import Agent

from sb3_marl.envs.scenarios._base import (
    ArenaParallelEnv,
    check_count,
    check_positive,
    sample_clear_position,
    sample_clear_positions,
)
from sb3_marl.envs.scenarios._targets import TargetsScenario
from sb3_marl.envs.scenarios._world import ArenaWorld, collision_pairs, entity_positions

#: obstacle count of the paper's spread scenarios by number of agents
PAPER_OBSTACLES = {3: 2, 6: 3, 9: 5}


class CoverageScenario(TargetsScenario):
    """The team coverage reward and the observation shared by spread and tunnel.

    Subclasses place the entities in ``layout``; the arguments are those of :class:`TargetsScenario`.
    """

    reward_type = "team"

    def observation(self, agent: Agent, world: ArenaWorld) -> np.ndarray:
        """``[vel, pos, targets - pos, obstacles - pos, other agents - pos]``."""
        return self.relative_observation(agent, [*self.targets, *self.obstacles, *self.agents])

    def collisions(self) -> int:
        """Number of overlapping agent-agent pairs plus overlapping agent-obstacle pairs."""
        return collision_pairs(*self.agent_collisions())

    def coverage_distance(self) -> float:
        """Sum over targets of the distance to the nearest agent."""
        agents, targets = entity_positions(self.agents), entity_positions(self.targets)
        dist = np.sqrt(np.sum(np.square(targets[:, None, :] - agents[None, :, :]), axis=-1))
        return float(dist.min(axis=1).sum())

    def global_reward(self, world: ArenaWorld) -> float:
        """Minus :meth:`coverage_distance`, minus ``collision_penalty`` times :meth:`collisions`."""
        return -self.coverage_distance() - self.collision_penalty * self.collisions()


class SpreadScenario(CoverageScenario):
    """Spread: agents, targets and obstacles placed uniformly at random in ``[-spawn_range, spawn_range]^2``.

    At a reset obstacles are drawn first, then agents clear of the obstacles and of each other, then targets
    far enough from the obstacles that an agent can sit on them without touching one.

    :param n_agents: number of agents and of targets
    :param n_obstacles: number of obstacles; ``None`` means the paper's 2, 3, 5 for 3, 6, 9 agents and
        ``n_agents // 2`` otherwise
    :param obstacle_size: radius of the obstacles
    :param spawn_range: half-width of the square where entities are placed
    :param kwargs: ``agent_size``, ``agent_accel``, ``agent_max_speed``, ``target_size``, ``collision_penalty``
        of :class:`~sb3_marl.envs.scenarios._targets.TargetsScenario`
    """

    def __init__(
        self,
        n_agents: int = 3,
        n_obstacles: int | None = None,
        obstacle_size: float = 0.1,
        spawn_range: float = 1.0,
        **kwargs: float,
    ) -> None:
        check_count(1, n_agents=n_agents)
        check_positive(spawn_range=spawn_range)
        if n_obstacles is None:
            n_obstacles = PAPER_OBSTACLES.get(n_agents, n_agents // 2)
        super().__init__(n_agents, n_obstacles, obstacle_size, **kwargs)
        self.spawn_range = spawn_range
        self.view_range = spawn_range + 0.2

    def layout(self, np_random: np.random.Generator) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
        """Draw obstacles, agents and targets at random (see the class docstring)."""
        low, high = -self.spawn_range, self.spawn_range
        obstacles = [np_random.uniform(low, high, 2) for _ in self.obstacles]
        agents = sample_clear_positions(np_random, low, high, [self.agent_size] * self.n_agents, obstacles, self.obstacle_size)
        target_gaps = [self.agent_size + self.obstacle_size] * len(obstacles)
        targets = [sample_clear_position(np_random, low, high, obstacles, target_gaps) for _ in self.targets]
        return agents, targets, obstacles


class SpreadEnv(ArenaParallelEnv):
    """The spread scenario as a PettingZoo ``ParallelEnv`` (team reward).

    :param n_agents: number of agents and of targets
    :param n_obstacles: number of obstacles (``None``: 2, 3, 5 for 3, 6, 9 agents, else ``n_agents // 2``)
    :param obstacle_size: radius of the obstacles
    :param spawn_range: half-width of the square where entities are placed
    :param agent_size: radius of the agents
    :param agent_accel: acceleration of the agents
    :param agent_max_speed: speed limit of the agents
    :param target_size: radius of the targets
    :param collision_penalty: penalty per overlapping agent-agent or agent-obstacle pair and step
    :param max_cycles: episode length
    :param continuous_actions: ``Box(0, 1, (5,))`` actions if true, ``Discrete(5)`` otherwise
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``
    """

    def __init__(
        self,
        n_agents: int = 3,
        n_obstacles: int | None = None,
        obstacle_size: float = 0.1,
        spawn_range: float = 1.0,
        agent_size: float = 0.1,
        agent_accel: float = 4.0,
        agent_max_speed: float = 1.3,
        target_size: float = 0.05,
        collision_penalty: float = 1.0,
        max_cycles: int = 100,
        continuous_actions: bool = True,
        render_mode: str | None = None,
    ) -> None:
        scenario = SpreadScenario(
            n_agents, n_obstacles, obstacle_size, spawn_range, agent_size=agent_size, agent_accel=agent_accel,
            agent_max_speed=agent_max_speed, target_size=target_size, collision_penalty=collision_penalty,
        )
        super().__init__(scenario, max_cycles, continuous_actions, render_mode)
        self.metadata = {**self.metadata, "name": f"spread_{n_agents}a"}


def parallel_env(**kwargs: Any) -> SpreadEnv:
    """Build a :class:`SpreadEnv`; keyword arguments as in its constructor."""
    return SpreadEnv(**kwargs)
