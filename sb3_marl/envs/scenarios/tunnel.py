"""Tunnel: N agents cross a narrow passage between two large obstacles to occupy N fixed targets.

Agents start at fixed places on the bottom side (``(-0.9, -0.9)``, ``(0, -0.9)``, ``(0.9, -0.9)`` for 3
agents), the targets are the mirror images on the top side, and two obstacles of radius 0.8 centred at
``(-1, 0)`` and ``(1, 0)`` leave a gap of width ``2 * (obstacle_offset - obstacle_size) = 0.4`` around
``x = 0``.  Reward and observation are those of spread (:mod:`sb3_marl.envs.scenarios.spread`): shared
team reward, minus the sum over targets of the distance to the nearest agent, minus the collision penalties.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sb3_marl.envs.scenarios._base import ArenaParallelEnv, check_positive
from sb3_marl.envs.scenarios._targets import TargetsScenario
from sb3_marl.envs.scenarios.spread import CoverageScenario


def row_positions(n: int, half_width: float, y: float) -> list[np.ndarray]:
    """``n`` points evenly spread over ``[-half_width, half_width]`` at height ``y`` (the centre for ``n = 1``).

    :param n: number of points
    :param half_width: half the width of the row
    :param y: height of the row
    :return: the points, left to right
    """
    xs = np.linspace(-half_width, half_width, n) if n > 1 else np.zeros(1)
    return [np.array([x, y]) for x in xs]


class TunnelLayout(TargetsScenario):
    """The fixed layout of tunnel and simple tunnel: two obstacles at ``(+-obstacle_offset, 0)`` leave a gap
    around ``x = 0`` between agents and targets placed in rows.

    Subclasses give :meth:`start_positions` and :meth:`target_positions`.

    :param n_agents: number of agents and of targets
    :param obstacle_size: radius of the two obstacles
    :param obstacle_offset: distance of the obstacle centres from ``x = 0``
    :param row_half_width: agents and targets are spread over ``[-row_half_width, row_half_width]``
    :param kwargs: ``agent_size``, ``agent_accel``, ``agent_max_speed``, ``target_size``, ``collision_penalty``
        of :class:`~sb3_marl.envs.scenarios._targets.TargetsScenario`
    """

    def __init__(
        self, n_agents: int, obstacle_size: float, obstacle_offset: float, row_half_width: float, **kwargs: float
    ) -> None:
        super().__init__(n_agents, 2, obstacle_size, **kwargs)
        check_positive(obstacle_offset=obstacle_offset, row_half_width=row_half_width)
        if self.gap_width_for(obstacle_offset, obstacle_size) <= 0:
            raise ValueError(f"obstacle_offset={obstacle_offset} <= obstacle_size={obstacle_size} closes the tunnel")
        self.obstacle_offset = obstacle_offset
        self.row_half_width = row_half_width

    @staticmethod
    def gap_width_for(obstacle_offset: float, obstacle_size: float) -> float:
        """Width of the passage between two obstacles of radius ``obstacle_size`` at ``(+-obstacle_offset, 0)``."""
        return 2 * (obstacle_offset - obstacle_size)

    @property
    def gap_width(self) -> float:
        """Width of the passage between the two obstacles (0.4 by default)."""
        return self.gap_width_for(self.obstacle_offset, self.obstacle_size)

    def start_positions(self) -> list[np.ndarray]:
        """The agents' start positions, in agent order."""
        raise NotImplementedError

    def target_positions(self) -> list[np.ndarray]:
        """The targets' positions, in target order."""
        raise NotImplementedError

    def layout(self, np_random: np.random.Generator) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
        """The fixed places (the layout does not depend on the seed)."""
        obstacles = [np.array([-self.obstacle_offset, 0.0]), np.array([self.obstacle_offset, 0.0])]
        return self.start_positions(), self.target_positions(), obstacles


class TunnelScenario(TunnelLayout, CoverageScenario):
    """Fixed layout: agents in a row at ``start_y``, targets in a row at ``target_y``, two obstacles at ``(+-offset, 0)``.

    :param n_agents: number of agents and of targets
    :param obstacle_size: radius of the two obstacles
    :param obstacle_offset: distance of the obstacle centres from ``x = 0``
    :param row_half_width: agents and targets are spread over ``[-row_half_width, row_half_width]``
    :param start_y: height of the agents' row
    :param target_y: height of the targets' row
    :param kwargs: ``agent_size``, ``agent_accel``, ``agent_max_speed``, ``target_size``, ``collision_penalty``
        of :class:`~sb3_marl.envs.scenarios._targets.TargetsScenario`
    """

    def __init__(
        self,
        n_agents: int = 3,
        obstacle_size: float = 0.8,
        obstacle_offset: float = 1.0,
        row_half_width: float = 0.9,
        start_y: float = -0.9,
        target_y: float = 0.9,
        **kwargs: float,
    ) -> None:
        super().__init__(n_agents, obstacle_size, obstacle_offset, row_half_width, **kwargs)
        self.start_y = start_y
        self.target_y = target_y
        self.view_range = max(row_half_width, abs(start_y), abs(target_y)) + 0.3

    def start_positions(self) -> list[np.ndarray]:
        """The agents' start positions, in agent order."""
        return row_positions(self.n_agents, self.row_half_width, self.start_y)

    def target_positions(self) -> list[np.ndarray]:
        """The targets' positions."""
        return row_positions(self.n_agents, self.row_half_width, self.target_y)


class TunnelEnv(ArenaParallelEnv):
    """The tunnel scenario as a PettingZoo ``ParallelEnv`` (team reward).

    :param n_agents: number of agents and of targets
    :param obstacle_size: radius of the two obstacles
    :param obstacle_offset: distance of the obstacle centres from ``x = 0`` (gap ``2 * (offset - size)``)
    :param row_half_width: agents and targets are spread over ``[-row_half_width, row_half_width]``
    :param start_y: height of the agents' row
    :param target_y: height of the targets' row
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
        obstacle_size: float = 0.8,
        obstacle_offset: float = 1.0,
        row_half_width: float = 0.9,
        start_y: float = -0.9,
        target_y: float = 0.9,
        agent_size: float = 0.1,
        agent_accel: float = 4.0,
        agent_max_speed: float = 1.3,
        target_size: float = 0.05,
        collision_penalty: float = 1.0,
        max_cycles: int = 100,
        continuous_actions: bool = True,
        render_mode: str | None = None,
    ) -> None:
        scenario = TunnelScenario(
            n_agents, obstacle_size, obstacle_offset, row_half_width, start_y, target_y, agent_size=agent_size,
            agent_accel=agent_accel, agent_max_speed=agent_max_speed, target_size=target_size,
            collision_penalty=collision_penalty,
        )
        super().__init__(scenario, max_cycles, continuous_actions, render_mode)
        self.metadata = {**self.metadata, "name": "tunnel"}


def parallel_env(**kwargs: Any) -> TunnelEnv:
    """Build a :class:`TunnelEnv`; keyword arguments as in its constructor."""
    return TunnelEnv(**kwargs)
