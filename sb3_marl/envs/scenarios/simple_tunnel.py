"""Simple tunnel: the tunnel geometry inside walls, agents at both ends, each chasing its own target.

Agent ``i`` starts at ``(x_i, -0.9)`` for even ``i`` and ``(x_i, 0.9)`` for odd ``i``, with the ``x_i``
evenly spread over ``[-0.9, 0.9]``; its own target ``i`` is at the other end, ``(x_i, +-0.9)``.  The two
obstacles of the tunnel (radius 0.8 at ``(-1, 0)`` and ``(1, 0)``) leave a 0.4 wide gap, and four walls
bound the arena ``[-1.1, 1.1]^2``: the walls push back with MPE's contact force and no agent's centre
ever crosses them (see :class:`~sb3_marl.envs.scenarios._world.ArenaWorld`), so agents cannot leave.

Individual reward of agent ``i``: minus its distance to target ``i``, minus ``collision_penalty`` for every
other agent, obstacle or wall it overlaps.

Observation of agent ``i``: ``[own velocity (2), own position (2), target i relative to the agent (2), the
obstacles relative to the agent (4), the other agents relative to the agent (2 (N - 1))]``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from mpe2._mpe_utils.core import Agent

from sb3_marl.envs.scenarios._base import ArenaParallelEnv, check_positive
from sb3_marl.envs.scenarios._world import ArenaWorld, entity_positions, wall_distances
from sb3_marl.envs.scenarios.tunnel import TunnelLayout, row_positions


class SimpleTunnelScenario(TunnelLayout):
    """Walled tunnel in which agent ``i`` must reach target ``i`` at the opposite end.

    :param n_agents: number of agents (and targets)
    :param obstacle_size: radius of the two obstacles
    :param obstacle_offset: distance of the obstacle centres from ``x = 0``
    :param row_half_width: agents and targets are spread over ``[-row_half_width, row_half_width]``
    :param end_y: the two ends are at heights ``-end_y`` and ``end_y``
    :param arena_half_width: the walls' inner faces are at ``x = +-arena_half_width``
    :param arena_half_height: the walls' inner faces are at ``y = +-arena_half_height``
    :param wall_thickness: thickness of the walls as drawn (walls are half-planes)
    :param agent_size: radius of the agents
    :param agent_accel: acceleration of the agents
    :param agent_max_speed: speed limit of the agents
    :param target_size: radius of the targets (drawing only: targets do not collide)
    :param collision_penalty: penalty per step for each agent, obstacle or wall an agent overlaps
    """

    reward_type = "individual"
    labelled_targets = True

    def __init__(
        self,
        n_agents: int = 3,
        obstacle_size: float = 0.8,
        obstacle_offset: float = 1.0,
        row_half_width: float = 0.9,
        end_y: float = 0.9,
        arena_half_width: float = 1.1,
        arena_half_height: float = 1.1,
        wall_thickness: float = 0.2,
        agent_size: float = 0.1,
        agent_accel: float = 4.0,
        agent_max_speed: float = 1.3,
        target_size: float = 0.05,
        collision_penalty: float = 1.0,
    ) -> None:
        check_positive(
            end_y=end_y, arena_half_width=arena_half_width, arena_half_height=arena_half_height, wall_thickness=wall_thickness
        )
        super().__init__(
            n_agents, obstacle_size, obstacle_offset, row_half_width, agent_size=agent_size, agent_accel=agent_accel,
            agent_max_speed=agent_max_speed, target_size=target_size, collision_penalty=collision_penalty,
        )
        if row_half_width + agent_size > arena_half_width or end_y + agent_size > arena_half_height:
            raise ValueError("Agents must start inside the walls: row_half_width / end_y + agent_size exceed the arena")
        self.end_y = end_y
        self.arena_half_width = arena_half_width
        self.arena_half_height = arena_half_height
        self.wall_thickness = wall_thickness
        self.view_range = max(arena_half_width, arena_half_height) + wall_thickness

    def make_world(self) -> ArenaWorld:
        """Create agents, their targets, the two obstacles and the four walls."""
        world = super().make_world()
        world.bounds = np.array([self.arena_half_width, self.arena_half_height])
        world.wall_thickness = self.wall_thickness
        self._bounds = world.bounds
        self._index = {agent.name: i for i, agent in enumerate(self.agents)}
        return world

    def start_positions(self) -> list[np.ndarray]:
        """Start of agent ``i``: ``(x_i, -end_y)`` for even ``i``, ``(x_i, end_y)`` for odd ``i``."""
        row = row_positions(self.n_agents, self.row_half_width, self.end_y)
        return [np.array([p[0], -p[1]]) if i % 2 == 0 else p for i, p in enumerate(row)]

    def target_positions(self) -> list[np.ndarray]:
        """Target ``i`` is agent ``i``'s start mirrored to the other end."""
        return [np.array([p[0], -p[1]]) for p in self.start_positions()]

    def observation(self, agent: Agent, world: ArenaWorld) -> np.ndarray:
        """``[vel, pos, own target - pos, obstacles - pos, other agents - pos]``."""
        return self.relative_observation(agent, [self.targets[self._index[agent.name]], *self.obstacles, *self.agents])

    def collisions(self) -> np.ndarray:
        """Per agent, how many other agents, obstacles and walls it overlaps."""
        others, obstacles = self.agent_collisions()
        walls = (wall_distances(entity_positions(self.agents), self._bounds) < self._agent_sizes[:, None]).sum(axis=1)
        return others + obstacles + walls

    def agent_rewards(self, world: ArenaWorld) -> np.ndarray:
        """Per agent: minus its distance to its own target, minus ``collision_penalty`` per collision."""
        distance = np.sqrt(np.sum(np.square(entity_positions(self.agents) - entity_positions(self.targets)), axis=1))
        return -distance - self.collision_penalty * self.collisions()

    def reward(self, agent: Agent, world: ArenaWorld) -> float:
        """The reward of ``agent``: its entry of :meth:`agent_rewards`."""
        return float(self.agent_rewards(world)[self._index[agent.name]])


class SimpleTunnelEnv(ArenaParallelEnv):
    """The simple tunnel scenario as a PettingZoo ``ParallelEnv`` (individual rewards).

    :param n_agents: number of agents (and targets)
    :param obstacle_size: radius of the two obstacles
    :param obstacle_offset: distance of the obstacle centres from ``x = 0`` (gap ``2 * (offset - size)``)
    :param row_half_width: agents and targets are spread over ``[-row_half_width, row_half_width]``
    :param end_y: the two ends are at heights ``-end_y`` and ``end_y``
    :param arena_half_width: the walls' inner faces are at ``x = +-arena_half_width``
    :param arena_half_height: the walls' inner faces are at ``y = +-arena_half_height``
    :param wall_thickness: thickness of the walls as drawn (walls are half-planes)
    :param agent_size: radius of the agents
    :param agent_accel: acceleration of the agents
    :param agent_max_speed: speed limit of the agents
    :param target_size: radius of the targets
    :param collision_penalty: penalty per step for each agent, obstacle or wall an agent overlaps
    :param max_cycles: episode length
    :param continuous_actions: ``Box(0, 1, (5,))`` actions if true, ``Discrete(5)`` otherwise
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``
    """

    def __init__(
        self,
        n_agents: int = 3,
        obstacle_size: float = 0.8,
        obstacle_offset: float = 1.0,
        row_half_width: float = 0.9,
        end_y: float = 0.9,
        arena_half_width: float = 1.1,
        arena_half_height: float = 1.1,
        wall_thickness: float = 0.2,
        agent_size: float = 0.1,
        agent_accel: float = 4.0,
        agent_max_speed: float = 1.3,
        target_size: float = 0.05,
        collision_penalty: float = 1.0,
        max_cycles: int = 100,
        continuous_actions: bool = True,
        render_mode: str | None = None,
    ) -> None:
        scenario = SimpleTunnelScenario(
            n_agents, obstacle_size, obstacle_offset, row_half_width, end_y, arena_half_width, arena_half_height,
            wall_thickness, agent_size, agent_accel, agent_max_speed, target_size, collision_penalty,
        )
        super().__init__(scenario, max_cycles, continuous_actions, render_mode)
        self.metadata = {**self.metadata, "name": f"simple_tunnel_{n_agents}a"}


def parallel_env(**kwargs: Any) -> SimpleTunnelEnv:
    """Build a :class:`SimpleTunnelEnv`; keyword arguments as in its constructor."""
    return SimpleTunnelEnv(**kwargs)
