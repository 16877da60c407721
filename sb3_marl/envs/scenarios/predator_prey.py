"""Obstacle predator-prey: learning predators chase a faster, scripted prey among obstacles.

MPE ``simple_tag`` geometry: predators of radius 0.075 (accel 3.0, max speed 1.0), a prey of radius 0.05
(accel 4.0, max speed 1.3), two obstacles of radius 0.2 placed uniformly in ``[-0.9, 0.9]^2``.  Only the
predators are agents of the ``ParallelEnv``; the prey moves by itself with ``prey_policy``:

- ``"random"`` (default, as in the paper): a uniformly random action in ``[0, 1]^5`` each step;
- ``"escape"``: full speed away from the nearest predator, steering back towards the centre on every axis
  where it is beyond ``0.9``;
- any callable ``obs -> action`` taking the prey's observation and returning a 5-vector in ``[0, 1]``
  (the MPE action ``[no-op, left, right, down, up]``).

Team reward, the same for every predator: ``capture_reward`` (10) per overlapping predator-prey pair, minus
``collision_penalty`` (1) per overlapping predator-predator pair and per overlapping predator-obstacle pair.

Observation of a predator: ``[own velocity (2), own position (2), obstacles relative to it (2 M), the other
predators relative to it (2 (P - 1)), the prey relative to it (2 K), the prey's velocity (2 K)]``.
Observation of a prey (what a callable ``prey_policy`` receives): ``[own velocity (2), own position (2),
obstacles relative to it (2 M), predators relative to it (2 P), other prey relative to it (2 (K - 1))]``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from mpe2._mpe_utils.core import Action, Agent

from sb3_marl.envs.scenarios._base import (
    MOVE_DIM,
    ArenaParallelEnv,
    ArenaScenario,
    check_count,
    check_non_negative,
    check_positive,
    move_force,
    sample_clear_positions,
)
from sb3_marl.envs.scenarios._world import (
    PREDATOR_COLOR,
    PREY_COLOR,
    ArenaWorld,
    Obstacle,
    agent_collisions,
    circle_overlaps,
    collision_pairs,
    entity_positions,
    entity_sizes,
    make_agents,
)

PreyPolicy = str | Callable[[np.ndarray], np.ndarray]
PREY_POLICIES = ("random", "escape")
#: beyond this coordinate the escape heuristic steers the prey back towards the centre
ESCAPE_BOUND = 0.9


class PredatorPreyScenario(ArenaScenario):
    """Predators (learning agents) and scripted prey among obstacles.

    :param n_predators: number of predators
    :param n_prey: number of prey
    :param n_obstacles: number of obstacles
    :param obstacle_size: radius of the obstacles
    :param obstacle_range: obstacles are placed uniformly in ``[-obstacle_range, obstacle_range]^2``
    :param spawn_range: predators and prey are placed uniformly in ``[-spawn_range, spawn_range]^2``, clear of
        the obstacles and of each other
    :param predator_size: radius of the predators
    :param predator_accel: acceleration of the predators
    :param predator_max_speed: speed limit of the predators
    :param prey_size: radius of the prey
    :param prey_accel: acceleration of the prey
    :param prey_max_speed: speed limit of the prey
    :param capture_reward: team reward per overlapping predator-prey pair and step
    :param collision_penalty: team penalty per overlapping predator-predator or predator-obstacle pair and step
    :param prey_policy: ``"random"``, ``"escape"`` or a callable ``obs -> action`` (see the module docstring)
    """

    reward_type = "team"

    def __init__(
        self,
        n_predators: int = 3,
        n_prey: int = 1,
        n_obstacles: int = 2,
        obstacle_size: float = 0.2,
        obstacle_range: float = 0.9,
        spawn_range: float = 1.0,
        predator_size: float = 0.075,
        predator_accel: float = 3.0,
        predator_max_speed: float = 1.0,
        prey_size: float = 0.05,
        prey_accel: float = 4.0,
        prey_max_speed: float = 1.3,
        capture_reward: float = 10.0,
        collision_penalty: float = 1.0,
        prey_policy: PreyPolicy = "random",
    ) -> None:
        check_count(1, n_predators=n_predators, n_prey=n_prey)
        check_count(0, n_obstacles=n_obstacles)
        check_positive(
            obstacle_size=obstacle_size, obstacle_range=obstacle_range, spawn_range=spawn_range, predator_size=predator_size,
            predator_accel=predator_accel, predator_max_speed=predator_max_speed, prey_size=prey_size, prey_accel=prey_accel,
            prey_max_speed=prey_max_speed,
        )
        check_non_negative("collision_penalty", collision_penalty)
        if not callable(prey_policy) and prey_policy not in PREY_POLICIES:
            raise ValueError(f"prey_policy must be one of {PREY_POLICIES} or a callable obs -> action, got {prey_policy!r}")
        self.n_predators = n_predators
        self.n_prey = n_prey
        self.n_obstacles = n_obstacles
        self.obstacle_size = obstacle_size
        self.obstacle_range = obstacle_range
        self.spawn_range = spawn_range
        self.predator_size = predator_size
        self.predator_accel = predator_accel
        self.predator_max_speed = predator_max_speed
        self.prey_size = prey_size
        self.prey_accel = prey_accel
        self.prey_max_speed = prey_max_speed
        self.capture_reward = capture_reward
        self.collision_penalty = collision_penalty
        self.prey_policy = prey_policy
        self.view_range = spawn_range + 0.2
        self._np_random = np.random.default_rng()

    def make_world(self) -> ArenaWorld:
        """Create predators, prey and obstacles (positions are set by ``reset_world``)."""
        self.predators = make_agents(
            "predator", self.n_predators, self.predator_size, self.predator_accel, self.predator_max_speed, PREDATOR_COLOR
        )
        self.prey = make_agents(
            "prey", self.n_prey, self.prey_size, self.prey_accel, self.prey_max_speed, PREY_COLOR, labelled=False
        )
        for agent in self.prey:
            agent.action_callback = self._prey_action
        self.obstacles = [Obstacle(f"obstacle_{i}", self.obstacle_size) for i in range(self.n_obstacles)]
        # The radii never change: computed once for the per-step reward.
        self._predator_sizes = entity_sizes(self.predators)
        self._prey_sizes = entity_sizes(self.prey)
        self._obstacle_sizes = entity_sizes(self.obstacles)
        return ArenaWorld([*self.predators, *self.prey], self.obstacles)

    def reset_world(self, world: ArenaWorld, np_random: np.random.Generator) -> None:
        """Place obstacles, then predators and prey clear of the obstacles and of each other, at random."""
        self._np_random = np_random
        obstacles = [np_random.uniform(-self.obstacle_range, self.obstacle_range, 2) for _ in self.obstacles]
        sizes = [agent.size for agent in world.agents]
        placed = sample_clear_positions(np_random, -self.spawn_range, self.spawn_range, sizes, obstacles, self.obstacle_size)
        self.place([*world.agents, *self.obstacles], placed + obstacles)

    def observation(self, agent: Agent, world: ArenaWorld) -> np.ndarray:
        """A predator's observation (see the module docstring); for prey see :meth:`prey_observation`."""
        if agent in self.prey:
            return self.prey_observation(agent)
        entities = [*self.obstacles, *self.predators, *self.prey]
        return self.relative_observation(agent, entities, *[prey.state.p_vel for prey in self.prey])

    def prey_observation(self, prey: Agent) -> np.ndarray:
        """``[vel, pos, obstacles - pos, predators - pos, other prey - pos]``: the input of a callable prey policy."""
        return self.relative_observation(prey, [*self.obstacles, *self.predators, *self.prey])

    def escape_action(self, prey: Agent) -> np.ndarray:
        """The escape heuristic: full speed away from the nearest predator, back inside beyond ``ESCAPE_BOUND``."""
        pos = prey.state.p_pos
        away = pos - entity_positions(self.predators)
        direction = away[np.argmin(np.sum(np.square(away), axis=1))]
        direction = direction / max(float(np.linalg.norm(direction)), 1e-9)
        direction = direction - np.sign(pos) * (np.abs(pos) > ESCAPE_BOUND)
        direction = direction / max(float(np.max(np.abs(direction))), 1e-9)
        x, y = direction
        return np.array([0.0, max(-x, 0.0), max(x, 0.0), max(-y, 0.0), max(y, 0.0)])

    def _prey_action(self, prey: Agent, world: ArenaWorld) -> Action:
        if self.prey_policy == "random":
            vector = self._np_random.uniform(0.0, 1.0, MOVE_DIM)
        elif self.prey_policy == "escape":
            vector = self.escape_action(prey)
        else:
            assert callable(self.prey_policy)  # __init__ accepts no other strings than "random" and "escape"
            vector = np.asarray(self.prey_policy(self.prey_observation(prey).astype(np.float32)), dtype=np.float64)
            if vector.shape != (MOVE_DIM,):
                raise ValueError(f"prey_policy must return an action of shape ({MOVE_DIM},), got {vector.shape}")
        action = Action()
        action.u = move_force(np.clip(vector, 0.0, 1.0), prey.accel)
        action.c = np.zeros(0)
        return action

    def counts(self) -> tuple[int, int]:
        """``(captures, collisions)``: overlapping predator-prey pairs, and overlapping predator-predator plus
        predator-obstacle pairs."""
        predators = entity_positions(self.predators)
        sizes = self._predator_sizes
        captures = circle_overlaps(predators, sizes, entity_positions(self.prey), self._prey_sizes).sum()
        collisions = agent_collisions(predators, sizes, entity_positions(self.obstacles), self._obstacle_sizes)
        return int(captures), collision_pairs(*collisions)

    def global_reward(self, world: ArenaWorld) -> float:
        """``capture_reward`` per capture minus ``collision_penalty`` per collision (see :meth:`counts`)."""
        captures, collisions = self.counts()
        return self.capture_reward * captures - self.collision_penalty * collisions


class PredatorPreyEnv(ArenaParallelEnv):
    """Obstacle predator-prey as a PettingZoo ``ParallelEnv``: the predators are the agents (team reward).

    :param n_predators: number of predators
    :param n_prey: number of prey
    :param n_obstacles: number of obstacles
    :param obstacle_size: radius of the obstacles
    :param obstacle_range: obstacles are placed uniformly in ``[-obstacle_range, obstacle_range]^2``
    :param spawn_range: predators and prey are placed uniformly in ``[-spawn_range, spawn_range]^2``
    :param predator_size: radius of the predators
    :param predator_accel: acceleration of the predators
    :param predator_max_speed: speed limit of the predators
    :param prey_size: radius of the prey
    :param prey_accel: acceleration of the prey
    :param prey_max_speed: speed limit of the prey
    :param capture_reward: team reward per overlapping predator-prey pair and step
    :param collision_penalty: team penalty per overlapping predator-predator or predator-obstacle pair and step
    :param prey_policy: ``"random"``, ``"escape"`` or a callable ``obs -> action``
    :param max_cycles: episode length
    :param continuous_actions: ``Box(0, 1, (5,))`` actions if true, ``Discrete(5)`` otherwise (the prey always
        acts continuously)
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``
    """

    def __init__(
        self,
        n_predators: int = 3,
        n_prey: int = 1,
        n_obstacles: int = 2,
        obstacle_size: float = 0.2,
        obstacle_range: float = 0.9,
        spawn_range: float = 1.0,
        predator_size: float = 0.075,
        predator_accel: float = 3.0,
        predator_max_speed: float = 1.0,
        prey_size: float = 0.05,
        prey_accel: float = 4.0,
        prey_max_speed: float = 1.3,
        capture_reward: float = 10.0,
        collision_penalty: float = 1.0,
        prey_policy: PreyPolicy = "random",
        max_cycles: int = 100,
        continuous_actions: bool = True,
        render_mode: str | None = None,
    ) -> None:
        scenario = PredatorPreyScenario(
            n_predators, n_prey, n_obstacles, obstacle_size, obstacle_range, spawn_range, predator_size, predator_accel,
            predator_max_speed, prey_size, prey_accel, prey_max_speed, capture_reward, collision_penalty, prey_policy,
        )
        super().__init__(scenario, max_cycles, continuous_actions, render_mode)
        self.metadata = {**self.metadata, "name": "predator_prey"}


def parallel_env(**kwargs: Any) -> PredatorPreyEnv:
    """Build a :class:`PredatorPreyEnv`; keyword arguments as in its constructor."""
    return PredatorPreyEnv(**kwargs)
