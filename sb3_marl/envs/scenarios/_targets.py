"""Base of the scenarios in which N agents go to N targets among obstacles (spread, tunnel, simple tunnel)."""

from __future__ import annotations

import numpy as np

from sb3_marl.envs.scenarios._base import ArenaScenario, check_count, check_non_negative, check_positive
from sb3_marl.envs.scenarios._world import (
    AGENT_COLOR,
    ArenaWorld,
    Obstacle,
    Target,
    agent_collisions,
    entity_positions,
    entity_sizes,
    make_agents,
)


class TargetsScenario(ArenaScenario):
    """N agents, N targets (not collidable) and M obstacles.

    Subclasses give the positions of a reset in :meth:`layout` and define the observation and the rewards.

    :param n_agents: number of agents and of targets
    :param n_obstacles: number of obstacles
    :param obstacle_size: radius of the obstacles
    :param agent_size: radius of the agents
    :param agent_accel: acceleration of the agents (force of a full action)
    :param agent_max_speed: speed limit of the agents
    :param target_size: radius of the targets (drawing only: targets do not collide)
    :param collision_penalty: penalty per collision and step
    """

    #: whether target ``i`` is drawn with the label ``i`` (when it belongs to agent ``i``)
    labelled_targets = False

    def __init__(
        self,
        n_agents: int,
        n_obstacles: int,
        obstacle_size: float,
        agent_size: float = 0.1,
        agent_accel: float = 4.0,
        agent_max_speed: float = 1.3,
        target_size: float = 0.05,
        collision_penalty: float = 1.0,
    ) -> None:
        check_count(1, n_agents=n_agents)
        check_count(0, n_obstacles=n_obstacles)
        check_positive(
            obstacle_size=obstacle_size, agent_size=agent_size, agent_accel=agent_accel, agent_max_speed=agent_max_speed,
            target_size=target_size,
        )
        check_non_negative("collision_penalty", collision_penalty)
        self.n_agents = n_agents
        self.n_obstacles = n_obstacles
        self.obstacle_size = obstacle_size
        self.agent_size = agent_size
        self.agent_accel = agent_accel
        self.agent_max_speed = agent_max_speed
        self.target_size = target_size
        self.collision_penalty = collision_penalty

    def make_world(self) -> ArenaWorld:
        """Create the agents, targets and obstacles (positions are set by ``reset_world``)."""
        self.agents = make_agents("agent", self.n_agents, self.agent_size, self.agent_accel, self.agent_max_speed, AGENT_COLOR)
        self.targets = [
            Target(f"target_{i}", self.target_size, str(i) if self.labelled_targets else "") for i in range(self.n_agents)
        ]
        self.obstacles = [Obstacle(f"obstacle_{i}", self.obstacle_size) for i in range(self.n_obstacles)]
        # The radii never change: computed once for the per-step collision counts.
        self._agent_sizes = entity_sizes(self.agents)
        self._obstacle_sizes = entity_sizes(self.obstacles)
        return ArenaWorld(self.agents, [*self.targets, *self.obstacles])

    def layout(self, np_random: np.random.Generator) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
        """The positions of a reset.

        :param np_random: the environment's random generator
        :return: the positions of the agents, of the targets and of the obstacles
        """
        raise NotImplementedError

    def reset_world(self, world: ArenaWorld, np_random: np.random.Generator) -> None:
        """Put the agents, targets and obstacles at rest at the places of :meth:`layout`."""
        agents, targets, obstacles = self.layout(np_random)
        self.place(self.agents, agents)
        self.place(self.targets, targets)
        self.place(self.obstacles, obstacles)

    def agent_collisions(self) -> tuple[np.ndarray, np.ndarray]:
        """Per agent, how many other agents and how many obstacles it overlaps."""
        return agent_collisions(
            entity_positions(self.agents), self._agent_sizes, entity_positions(self.obstacles), self._obstacle_sizes
        )
