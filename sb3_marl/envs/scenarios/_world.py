"""MPE physics extended with walls, typed entities and vectorised contacts.

The contact model is MPE's: two colliding circles at distance ``d`` whose radii sum to ``d_min`` push each
other apart with the force ``contact_force * k * softplus((d_min - d) / k)`` along the line between their
centres (``k`` is ``contact_margin``).  :class:`ArenaWorld` computes those forces for all pairs at once with
numpy instead of MPE's double Python loop (same law, same numbers up to rounding) and adds the same law
for the walls of a bounded arena (see :class:`ArenaWorld`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from mpe2._mpe_utils.core import Agent, Entity, Landmark, World

# Colours (RGB in [0, 1]) shared by the scenarios and the renderer.
AGENT_COLOR = np.array([0.25, 0.45, 0.85])
PREDATOR_COLOR = np.array([0.85, 0.30, 0.30])
PREY_COLOR = np.array([0.30, 0.75, 0.35])
TARGET_COLOR = np.array([0.95, 0.65, 0.15])
OBSTACLE_COLOR = np.array([0.30, 0.30, 0.30])
WALL_COLOR = np.array([0.55, 0.35, 0.20])


class ArenaAgent(Agent):
    """An MPE agent with a short ``label`` drawn on it (its index)."""

    def __init__(self, name: str, label: str = "") -> None:
        super().__init__()
        self.name = name
        self.label = label
        self.silent = True


def make_agents(
    prefix: str, n: int, size: float, accel: float, max_speed: float, color: np.ndarray, labelled: bool = True
) -> list[ArenaAgent]:
    """``n`` agents named ``{prefix}_{i}`` with the same physics and colour.

    :param prefix: start of the names
    :param n: number of agents
    :param size: radius
    :param accel: acceleration (force of a full action)
    :param max_speed: speed limit
    :param color: RGB in [0, 1]
    :param labelled: whether agent ``i`` is drawn with the label ``i``
    :return: the agents, in index order
    """
    agents = [ArenaAgent(f"{prefix}_{i}", str(i) if labelled else "") for i in range(n)]
    for agent in agents:
        agent.size, agent.accel, agent.max_speed, agent.color = size, accel, max_speed, color
    return agents


class Target(Landmark):
    """A goal location: immovable and not collidable, drawn as a ring with its ``label``."""

    def __init__(self, name: str, size: float, label: str = "") -> None:
        super().__init__()
        self.name = name
        self.label = label
        self.size = size
        self.collide = False
        self.movable = False
        self.color = TARGET_COLOR


class Obstacle(Landmark):
    """An immovable circle that agents collide with."""

    def __init__(self, name: str, size: float) -> None:
        super().__init__()
        self.name = name
        self.size = size
        self.collide = True
        self.movable = False
        self.color = OBSTACLE_COLOR


# Inward normals of the four walls of a bounded arena: left, right, bottom, top.
WALL_NORMALS = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


def wall_distances(positions: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Distance from points to the four walls of the arena ``[-bx, bx] x [-by, by]`` (negative beyond a wall).

    :param positions: points, shape ``(n, 2)``
    :param bounds: the half extents ``(bx, by)``
    :return: distances ``(n, 4)`` to the left, right, bottom and top wall
    """
    x, y = positions[:, 0], positions[:, 1]
    return np.stack([x + bounds[0], bounds[0] - x, y + bounds[1], bounds[1] - y], axis=1)


def circle_overlaps(pos_a: np.ndarray, size_a: np.ndarray, pos_b: np.ndarray, size_b: np.ndarray) -> np.ndarray:
    """Which circles of set A overlap which circles of set B (distance of centres < sum of radii).

    :param pos_a: centres ``(n, 2)``
    :param size_a: radii ``(n,)``
    :param pos_b: centres ``(m, 2)``
    :param size_b: radii ``(m,)``
    :return: boolean matrix ``(n, m)``
    """
    dist = np.sqrt(np.sum(np.square(pos_a[:, None, :] - pos_b[None, :, :]), axis=-1))
    return dist < size_a[:, None] + size_b[None, :]


class ArenaWorld(World):
    """An MPE :class:`World` with vectorised contact forces and, optionally, walls around the arena.

    With ``bounds = (bx, by)`` the arena ``[-bx, bx] x [-by, by]`` is walled: each wall is a half-plane that
    pushes a colliding entity back with MPE's contact law (penetration measured from the entity's rim), and
    since that soft force lets a fast entity sink in, the entity's centre is also kept inside the arena (its
    position clamped to the wall, its outward velocity zeroed).  ``wall_thickness`` is for drawing only.

    :param agents: the agents, learning and scripted
    :param landmarks: the immovable entities (targets, obstacles)
    """

    def __init__(self, agents: Sequence[Agent] = (), landmarks: Sequence[Landmark] = ()) -> None:
        super().__init__()
        self.agents = list(agents)
        self.landmarks = list(landmarks)
        self.bounds: np.ndarray | None = None
        self.wall_thickness = 0.2

    def apply_environment_force(self, p_force: list[np.ndarray | float | None]) -> list[np.ndarray | float | None]:
        """Add the contact forces of all colliding entity pairs and of the walls to ``p_force``.

        :param p_force: per-entity force so far (``None`` when none), indexed like ``self.entities``
        :return: the updated list
        """
        entities = self.entities
        colliders = [i for i, entity in enumerate(entities) if entity.collide]
        if not colliders:
            return p_force
        pos = np.array([entities[i].state.p_pos for i in colliders])
        size = np.array([entities[i].size for i in colliders])
        k = self.contact_margin
        delta = pos[:, None, :] - pos[None, :, :]
        dist = np.sqrt(np.sum(np.square(delta), axis=-1))
        np.fill_diagonal(dist, np.inf)  # no force on itself: penetration and direction both vanish
        penetration = np.logaddexp(0.0, -(dist - (size[:, None] + size[None, :])) / k) * k
        direction = delta / np.maximum(dist, 1e-12)[..., None]  # zero for coincident centres (no defined direction)
        force = self.contact_force * np.sum(direction * penetration[..., None], axis=1)
        if self.bounds is not None:
            wall_penetration = np.logaddexp(0.0, -(wall_distances(pos, self.bounds) - size[:, None]) / k) * k
            force += self.contact_force * wall_penetration @ WALL_NORMALS
        for row, i in enumerate(colliders):
            if entities[i].movable:
                previous = p_force[i]
                p_force[i] = force[row] if previous is None else previous + force[row]
        return p_force

    def integrate_state(self, p_force: list[np.ndarray | float | None]) -> None:
        """MPE's integration, then keep the centres of colliding movable entities inside the walls."""
        super().integrate_state(p_force)
        if self.bounds is None:
            return
        for entity in self.entities:
            if entity.movable and entity.collide:
                state = entity.state
                outside = np.abs(state.p_pos) > self.bounds
                if np.any(outside):
                    state.p_pos = np.clip(state.p_pos, -self.bounds, self.bounds)
                    state.p_vel = np.where(outside & (state.p_vel * state.p_pos > 0), 0.0, state.p_vel)


def entity_positions(entities: list[Entity] | list[Agent] | list[Landmark]) -> np.ndarray:
    """Stack the positions of ``entities`` into an ``(n, 2)`` array (``(0, 2)`` when empty)."""
    if not entities:
        return np.zeros((0, 2))
    return np.array([entity.state.p_pos for entity in entities])


def entity_sizes(entities: list[Entity] | list[Agent] | list[Landmark]) -> np.ndarray:
    """The radii of ``entities`` as an ``(n,)`` array."""
    return np.array([entity.size for entity in entities], dtype=np.float64)


def agent_collisions(
    positions: np.ndarray, sizes: np.ndarray, obstacle_positions: np.ndarray, obstacle_sizes: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per agent, how many other agents and how many obstacles it overlaps.

    :param positions: the agents' centres ``(n, 2)``
    :param sizes: the agents' radii ``(n,)``
    :param obstacle_positions: the obstacles' centres ``(m, 2)``
    :param obstacle_sizes: the obstacles' radii ``(m,)``
    :return: the two counts, each ``(n,)``
    """
    others = circle_overlaps(positions, sizes, positions, sizes).sum(axis=1) - 1  # every agent overlaps itself
    return others, circle_overlaps(positions, sizes, obstacle_positions, obstacle_sizes).sum(axis=1)


def collision_pairs(others: np.ndarray, obstacles: np.ndarray) -> int:
    """Number of overlapping agent-agent pairs plus overlapping agent-obstacle pairs.

    :param others: per agent, how many other agents it overlaps (see :func:`agent_collisions`)
    :param obstacles: per agent, how many obstacles it overlaps
    :return: the count
    """
    return int(others.sum() // 2 + obstacles.sum())  # both agents of an overlapping pair count it
