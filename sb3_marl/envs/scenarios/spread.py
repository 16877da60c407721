"""Spread: N agents occupy N targets among obstacles (the paper's ``spread-3a``, ``-6a``, ``-9a``).

Targets and obstacles are placed at random at every reset; the team reward is minus the sum over targets
of the distance to the nearest agent, minus ``collision_penalty`` for every overlapping agent-agent pair
and every overlapping agent-obstacle pair (circles overlap when the distance of their centres is below the
sum of their radii).

Observation of each agent: ``[own velocity (2), own position (2), positions of the targets relative to the
agent (2 N), of the obstacles (2 M), of the other agents (2 (N - 1))]``.
"""

from __future__ import annotations

import numpy as np
from mpe2._mpe_utils.core import Agent

from sb3_marl.envs.scenarios._base import ArenaParallelEnv, ArenaScenario, check_count, check_positive, sample_clear_position
from sb3_marl.envs.scenarios._world import (
    AGENT_COLOR,
    ArenaAgent,
    ArenaWorld,
    Obstacle,
    Target,
    circle_overlaps,
    entity_positions,
    entity_sizes,
)

#: obstacle count of the paper's spread scenarios by number of agents
PAPER_OBSTACLES = {3: 2, 6: 3, 9: 5}


class CoverageScenario(ArenaScenario):
    """N agents, N targets, M obstacles and the team coverage reward shared by spread and tunnel.

    Subclasses place the entities in ``reset_world``.

    :param n_agents: number of agents and of targets
    :param n_obstacles: number of obstacles
    :param obstacle_size: radius of the obstacles
    :param agent_size: radius of the agents
    :param agent_accel: acceleration of the agents (force of a full action)
    :param agent_max_speed: speed limit of the agents
    :param target_size: radius of the targets (drawing only: targets do not collide)
    :param collision_penalty: penalty per overlapping pair and step
    """

    reward_type = "team"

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
        if collision_penalty < 0:
            raise ValueError(f"collision_penalty must be >= 0, got {collision_penalty}")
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
        world = ArenaWorld()
        world.dim_c = 0
        self.agents = [ArenaAgent(f"agent_{i}", str(i)) for i in range(self.n_agents)]
        for agent in self.agents:
            agent.size = self.agent_size
            agent.accel = self.agent_accel
            agent.max_speed = self.agent_max_speed
            agent.color = AGENT_COLOR
        self.targets = [Target(f"target_{i}", self.target_size) for i in range(self.n_agents)]
        self.obstacles = [Obstacle(f"obstacle_{i}", self.obstacle_size) for i in range(self.n_obstacles)]
        world.agents = list(self.agents)
        world.landmarks = [*self.targets, *self.obstacles]
        self._agent_sizes = entity_sizes(self.agents)
        self._obstacle_sizes = entity_sizes(self.obstacles)
        return world

    def observation(self, agent: Agent, world: ArenaWorld) -> np.ndarray:
        """``[vel, pos, targets - pos, obstacles - pos, other agents - pos]``."""
        pos = agent.state.p_pos
        relative = [entity.state.p_pos - pos for entity in [*self.targets, *self.obstacles]]
        relative += [other.state.p_pos - pos for other in self.agents if other is not agent]
        return np.concatenate([agent.state.p_vel, pos, *relative])

    def collisions(self) -> int:
        """Number of overlapping agent-agent pairs plus overlapping agent-obstacle pairs."""
        agents = entity_positions(self.agents)
        pairs = np.triu(circle_overlaps(agents, self._agent_sizes, agents, self._agent_sizes), k=1).sum()
        hits = circle_overlaps(agents, self._agent_sizes, entity_positions(self.obstacles), self._obstacle_sizes).sum()
        return int(pairs + hits)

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
        of :class:`CoverageScenario`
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

    def reset_world(self, world: ArenaWorld, np_random: np.random.Generator) -> None:
        """Place obstacles, agents and targets at random (see the class docstring)."""
        low, high = -self.spawn_range, self.spawn_range
        obstacles = [np_random.uniform(low, high, 2) for _ in self.obstacles]
        agents: list[np.ndarray] = []
        for _ in self.agents:
            gaps = [self.agent_size + self.obstacle_size] * len(obstacles) + [2 * self.agent_size] * len(agents)
            agents.append(sample_clear_position(np_random, low, high, obstacles + agents, gaps))
        target_gaps = [self.agent_size + self.obstacle_size] * len(obstacles)
        targets = [sample_clear_position(np_random, low, high, obstacles, target_gaps) for _ in self.targets]
        self.place(self.obstacles, obstacles)
        self.place(self.agents, agents)
        self.place(self.targets, targets)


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


def parallel_env(**kwargs: object) -> SpreadEnv:
    """Build a :class:`SpreadEnv`; keyword arguments as in its constructor."""
    return SpreadEnv(**kwargs)  # type: ignore[arg-type]
