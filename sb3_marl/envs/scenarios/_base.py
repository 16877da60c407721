"""Shared scenario base class and the native PettingZoo ``ParallelEnv`` that runs every scenario."""

from __future__ import annotations

from typing import Any, Literal, cast

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from mpe2._mpe_utils.core import Agent, Entity
from mpe2._mpe_utils.scenario import BaseScenario
from pettingzoo import ParallelEnv

from sb3_marl.envs.scenarios._world import WALL_COLOR, ArenaWorld, Obstacle, Target

RewardType = Literal["team", "individual"]
RENDER_MODES = ("human", "rgb_array")
# The MPE movement action: [no-op, left, right, down, up].
MOVE_DIM = 5


def check_positive(**values: float) -> None:
    """Raise a ``ValueError`` naming every argument that is not a positive number.

    :param values: argument name -> value
    """
    bad = [f"{name}={value!r}" for name, value in values.items() if not value > 0]
    if bad:
        raise ValueError(f"These arguments must be positive: {', '.join(bad)}")


def check_count(minimum: int, **values: int) -> None:
    """Raise a ``ValueError`` naming every argument that is not an integer ``>= minimum``.

    :param minimum: smallest allowed value
    :param values: argument name -> value
    """
    bad = [f"{name}={value!r}" for name, value in values.items() if not (isinstance(value, int) and value >= minimum)]
    if bad:
        raise ValueError(f"These arguments must be integers >= {minimum}: {', '.join(bad)}")


def check_non_negative(name: str, value: float) -> None:
    """Raise a ``ValueError`` if the argument ``name`` is negative.

    :param name: the argument's name
    :param value: its value
    """
    if value < 0:
        raise ValueError(f"{name} must be >= 0, got {value}")


def move_force(action: np.ndarray, accel: float) -> np.ndarray:
    """MPE's mapping of a continuous movement action ``[no-op, left, right, down, up]`` to a force.

    :param action: 5 numbers in [0, 1]
    :param accel: the agent's acceleration (force scale)
    :return: the 2-d force
    """
    return np.array([action[2] - action[1], action[4] - action[3]], dtype=np.float64) * accel


def sample_clear_position(
    np_random: np.random.Generator,
    low: float,
    high: float,
    centres: list[np.ndarray],
    min_dists: list[float],
    max_tries: int = 10_000,
) -> np.ndarray:
    """Draw a point uniformly from ``[low, high]^2`` at least ``min_dists[j]`` away from each ``centres[j]``.

    :param np_random: the environment's random generator
    :param low: lower bound of both coordinates
    :param high: upper bound of both coordinates
    :param centres: points to keep away from
    :param min_dists: the distance to keep from each of them
    :param max_tries: rejection-sampling budget
    :return: the point
    """
    blockers = np.array(centres).reshape(-1, 2)
    gaps = np.array(min_dists, dtype=np.float64)
    for _ in range(max_tries):
        point = np_random.uniform(low, high, 2)
        if np.all(np.sqrt(np.sum(np.square(blockers - point), axis=1)) >= gaps):
            return point
    raise ValueError(
        f"Could not place an entity in [{low}, {high}]^2 clear of {len(centres)} others after {max_tries} draws: "
        "use fewer or smaller agents and obstacles, or a larger spawn range"
    )


def sample_clear_positions(
    np_random: np.random.Generator,
    low: float,
    high: float,
    sizes: list[float],
    obstacles: list[np.ndarray],
    obstacle_size: float,
) -> list[np.ndarray]:
    """Place circles one after the other, each clear of the obstacles and of the circles placed before it.

    :param np_random: the environment's random generator
    :param low: lower bound of both coordinates
    :param high: upper bound of both coordinates
    :param sizes: the circles' radii, in placement order
    :param obstacles: the obstacles' centres
    :param obstacle_size: the obstacles' radius
    :return: one centre per circle (see :func:`sample_clear_position`)
    """
    placed: list[np.ndarray] = []
    for i, size in enumerate(sizes):
        gaps = [size + obstacle_size] * len(obstacles) + [size + other for other in sizes[:i]]
        placed.append(sample_clear_position(np_random, low, high, obstacles + placed, gaps))
    return placed


class ArenaScenario(BaseScenario):
    """Base class of the scenarios: an MPE :class:`BaseScenario` that builds an :class:`ArenaWorld`.

    Subclasses set :attr:`reward_type` and :attr:`view_range` and implement ``make_world``,
    ``reset_world``, ``observation`` and either ``global_reward`` (team reward, the same for every learning
    agent) or ``agent_rewards`` and ``reward`` (individual rewards).
    """

    #: ``"team"`` when every learning agent receives the same reward, ``"individual"`` otherwise
    reward_type: RewardType = "team"
    #: half-width of the square the renderer shows (it zooms out if an entity leaves it)
    view_range: float = 1.2

    def reward(self, agent: Agent, world: ArenaWorld) -> float:
        """The reward of ``agent``; for a team reward that is ``global_reward``."""
        return self.global_reward(world)

    @staticmethod
    def place(entities: list[Entity], positions: list[np.ndarray]) -> None:
        """Put ``entities`` at ``positions`` at rest (agents also get an empty communication state).

        :param entities: the entities
        :param positions: one 2-d position per entity
        """
        for entity, position in zip(entities, positions, strict=True):
            entity.state.p_pos = np.array(position, dtype=np.float64)
            entity.state.p_vel = np.zeros(2)
            if isinstance(entity, Agent):
                entity.state.c = np.zeros(0)

    @staticmethod
    def relative_observation(agent: Agent, entities: list[Entity], *extra: np.ndarray) -> np.ndarray:
        """``[own velocity, own position, positions of entities relative to the agent, *extra]``.

        :param agent: the observing agent
        :param entities: the entities it sees, in observation order (``agent`` itself is skipped if listed)
        :param extra: further arrays appended as they are
        :return: the observation
        """
        pos = agent.state.p_pos
        relative = [entity.state.p_pos - pos for entity in entities if entity is not agent]
        return np.concatenate([agent.state.p_vel, pos, *relative, *extra])

    def agent_rewards(self, world: ArenaWorld) -> np.ndarray:
        """The rewards of all learning agents in order, computed at once (the env calls this after each step)."""
        return np.full(len(world.policy_agents), self.global_reward(world))


class ArenaParallelEnv(ParallelEnv[str, np.ndarray, np.ndarray]):
    """A native PettingZoo ``ParallelEnv`` running an :class:`ArenaScenario` on MPE physics.

    The learning agents are the world's agents without an ``action_callback`` (scripted agents such as the
    prey of predator-prey move by themselves).  Every learning agent acts with the MPE movement action
    ``[no-op, left, right, down, up]``: a ``Box(0, 1, (5,))`` (values outside are clipped) or, with
    ``continuous_actions=False``, ``Discrete(5)``.  Episodes are truncated after ``max_cycles`` steps and
    never terminate earlier.

    Whether the reward is shared is the attribute ``reward_type`` (``"team"`` or ``"individual"``),
    reachable as ``env.unwrapped.reward_type``.  :meth:`state` is the concatenation of the learning
    agents' observations (the paper's joint observation), like mpe2's ``state()``.

    :param scenario: the scenario to run
    :param max_cycles: episode length in steps
    :param continuous_actions: ``Box`` actions if true, ``Discrete(5)`` otherwise
    :param render_mode: ``None``, ``"rgb_array"`` (``render()`` returns an image) or ``"human"`` (a window)
    """

    metadata: dict[str, Any] = {
        "render_modes": list(RENDER_MODES), "render_fps": 10, "name": "arena", "is_parallelizable": True
    }

    def __init__(
        self,
        scenario: ArenaScenario,
        max_cycles: int = 100,
        continuous_actions: bool = True,
        render_mode: str | None = None,
    ) -> None:
        check_count(1, max_cycles=max_cycles)
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}")
        self.scenario = scenario
        self.max_cycles = max_cycles
        self.continuous_actions = continuous_actions
        self.render_mode = render_mode
        self.np_random, _ = seeding.np_random(None)
        self.world: ArenaWorld = scenario.make_world()
        scenario.reset_world(self.world, self.np_random)
        self._learners = self.world.policy_agents
        self.possible_agents = [agent.name for agent in self._learners]
        self.agents: list[str] = []
        self.steps = 0
        obs_dims = [len(scenario.observation(agent, self.world)) for agent in self._learners]
        self.observation_spaces = {
            name: spaces.Box(-np.inf, np.inf, shape=(dim,), dtype=np.float32)
            for name, dim in zip(self.possible_agents, obs_dims, strict=True)
        }
        self.action_spaces: dict[str, spaces.Space] = {
            name: spaces.Box(0.0, 1.0, shape=(MOVE_DIM,), dtype=np.float32)
            if continuous_actions
            else spaces.Discrete(MOVE_DIM)
            for name in self.possible_agents
        }
        self.state_space = spaces.Box(-np.inf, np.inf, shape=(sum(obs_dims),), dtype=np.float32)
        self._surface: Any = None
        self._font: Any = None
        self._window: Any = None
        self._clock: Any = None

    @property
    def reward_type(self) -> RewardType:
        """``"team"`` when all learning agents get the same reward, ``"individual"`` otherwise."""
        return self.scenario.reward_type

    def observation_space(self, agent: str) -> spaces.Space:
        """The observation space of ``agent`` (always the same object)."""
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        """The action space of ``agent`` (always the same object)."""
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode; the same ``seed`` gives the same episode.

        :param seed: seed of the environment's random generator (kept as it is when ``None``)
        :param options: unused
        :return: observations and (empty) infos per agent
        """
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        self.scenario.reset_world(self.world, self.np_random)
        self.agents = self.possible_agents[:]
        self.steps = 0
        if self.render_mode == "human":
            self.render()
        return self._observations(), {name: {} for name in self.agents}

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict]]:
        """Apply one action per live agent and advance the physics by one step.

        :param actions: agent name -> action
        :return: observations, rewards, terminations, truncations, infos
        """
        if not self.agents:
            raise RuntimeError("The episode is over (or never started): call reset() before step()")
        missing = [name for name in self.agents if name not in actions]
        if missing:
            raise ValueError(f"No action given for agents {missing}")
        for agent in self._learners:
            agent.action.u = self._force(agent, actions[agent.name])
            agent.action.c = np.zeros(self.world.dim_c)
        self.world.step()
        self.steps += 1
        rewards = dict(zip(self.possible_agents, self.scenario.agent_rewards(self.world).tolist(), strict=True))
        observations = self._observations()
        truncated = self.steps >= self.max_cycles
        terminations = dict.fromkeys(self.agents, False)
        truncations = dict.fromkeys(self.agents, truncated)
        infos: dict[str, dict] = {name: {} for name in self.agents}
        if truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    #: ``state()`` is the joint observation: the VecEnv need not store it beside the observations
    state_is_joint_observation = True

    def state(self) -> np.ndarray:
        """The global state: all learning agents' observations, concatenated in agent order."""
        return np.concatenate([self.scenario.observation(agent, self.world) for agent in self._learners]).astype(np.float32)

    def _observations(self) -> dict[str, np.ndarray]:
        return {agent.name: self.scenario.observation(agent, self.world).astype(np.float32) for agent in self._learners}

    def _force(self, agent: Agent, action: Any) -> np.ndarray:
        accel = 5.0 if agent.accel is None else agent.accel
        if self.continuous_actions:
            vector = np.asarray(action, dtype=np.float64)
            if vector.shape != (MOVE_DIM,):
                raise ValueError(f"Action of {agent.name} must have shape ({MOVE_DIM},), got {vector.shape}")
            if not np.isfinite(vector).all():  # as mpe2's envs refuse them
                raise ValueError(f"step() cannot take a NaN or infinite action: {agent.name} got {vector}")
            return move_force(np.clip(vector, 0.0, 1.0), accel)
        index = int(action)
        if not 0 <= index < MOVE_DIM:
            raise ValueError(f"Discrete action of {agent.name} must be in 0..{MOVE_DIM - 1}, got {action!r}")
        return move_force(np.eye(MOVE_DIM)[index], accel)

    # ------------------------------------------------------------------ rendering

    def render(self) -> np.ndarray | None:
        """Draw the current state: an ``(H, W, 3)`` uint8 image for ``"rgb_array"``, a window for ``"human"``."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() was called on an env made with render_mode=None; pass 'rgb_array' or 'human'")
            return None
        import pygame

        if self._surface is None:
            pygame.font.init()
            self._surface = pygame.Surface((600, 600))
            self._font = pygame.font.Font(None, 28)
        self._draw(pygame)
        if self.render_mode == "rgb_array":
            return np.transpose(np.array(pygame.surfarray.pixels3d(self._surface)), axes=(1, 0, 2))
        if self._window is None:
            pygame.display.init()
            self._window = pygame.display.set_mode(self._surface.get_size())
            self._clock = pygame.time.Clock()
        self._window.blit(self._surface, (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.metadata["render_fps"])
        return None

    def _draw(self, pygame: Any) -> None:
        surface = self._surface
        width, height = surface.get_size()
        movers = [entity for entity in self.world.entities if entity.movable]
        reach = max((float(np.max(np.abs(entity.state.p_pos))) + entity.size for entity in movers), default=0.0)
        scale = min(width, height) / 2 / max(self.scenario.view_range, reach)

        def pixel(point: np.ndarray) -> tuple[float, float]:
            return width / 2 + point[0] * scale, height / 2 - point[1] * scale

        def rgb(color: np.ndarray) -> tuple[int, int, int]:
            return cast(tuple[int, int, int], tuple(int(c) for c in np.clip(color * 255, 0, 255)))  # colors are RGB

        surface.fill((255, 255, 255))
        landmarks = self.world.landmarks
        for entity in [e for e in landmarks if isinstance(e, Obstacle)]:
            pygame.draw.circle(surface, rgb(entity.color), pixel(entity.state.p_pos), max(entity.size * scale, 2.0))
        if self.world.bounds is not None:  # drawn over the obstacles: they end at the walls
            bx, by = self.world.bounds
            t = self.world.wall_thickness
            for lower, upper in [((-bx - t, -by - t), (-bx, by + t)), ((bx, -by - t), (bx + t, by + t)),
                                 ((-bx, -by - t), (bx, -by)), ((-bx, by), (bx, by + t))]:
                left, top = pixel(np.array([lower[0], upper[1]]))
                right, bottom = pixel(np.array([upper[0], lower[1]]))
                pygame.draw.rect(surface, rgb(WALL_COLOR), pygame.Rect(left, top, right - left + 1, bottom - top + 1))
        for entity in [e for e in landmarks if isinstance(e, Target)]:
            centre, radius = pixel(entity.state.p_pos), max(entity.size * scale, 2.0)
            pygame.draw.circle(surface, rgb(entity.color), centre, radius + 3, 5)
            self._label(pygame, entity.label, (centre[0] + radius + 4, centre[1] - radius - 14), (120, 70, 0))
        for agent in self.world.agents:
            centre, radius = pixel(agent.state.p_pos), max(agent.size * scale, 2.0)
            pygame.draw.circle(surface, rgb(agent.color), centre, radius)
            pygame.draw.circle(surface, (0, 0, 0), centre, radius, 2)
            self._label(pygame, getattr(agent, "label", ""), centre, (255, 255, 255), centred=True)

    def _label(
        self, pygame: Any, text: str, where: tuple[float, float], color: tuple[int, int, int], centred: bool = False
    ) -> None:
        if not text:
            return
        image = self._font.render(text, True, color)
        rect = image.get_rect(center=where) if centred else image.get_rect(topleft=where)
        self._surface.blit(image, rect)

    def close(self) -> None:
        """Close the render window, if any."""
        if self._window is not None:
            import pygame

            pygame.display.quit()
            self._window = None
