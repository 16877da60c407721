"""The paper's scenarios: PettingZoo API, seeding, rewards on hand-placed states, geometry, a scripted baseline."""

import numpy as np
import pytest
from mpe2._mpe_utils.core import World
from pettingzoo.test import parallel_api_test, parallel_seed_test

from sb3_marl.envs import list_envs, make_env, mpe2_env_ids
from sb3_marl.envs.registry import SCENARIOS
from sb3_marl.envs.scenarios import PredatorPreyEnv, SimpleTunnelEnv, SpreadEnv, TunnelEnv

NAMES = ["predator-prey", "spread-3a", "spread-6a", "spread-9a", "tunnel", "simple-tunnel-3a", "simple-tunnel-6a"]
RANDOM_LAYOUT = ["predator-prey", "spread-3a", "spread-6a", "spread-9a"]
FIXED_LAYOUT = ["tunnel", "simple-tunnel-3a", "simple-tunnel-6a"]
NOOP = np.array([1.0, 0.0, 0.0, 0.0, 0.0], dtype=np.float32)
UP = np.array([0.0, 0.0, 0.0, 0.0, 1.0], dtype=np.float32)


def noop_actions(env):
    return dict.fromkeys(env.agents, NOOP)


def put(entity, x, y):
    entity.state.p_pos = np.array([x, y], dtype=np.float64)
    entity.state.p_vel = np.zeros(2)


def step_in_place(env):
    """One no-op step from rest: MPE moves positions with the old (zero) velocity, so the state is unchanged."""
    before = [entity.state.p_pos.copy() for entity in env.world.entities]
    _, rewards, *_ = env.step(noop_actions(env))
    for entity, position in zip(env.world.entities, before, strict=True):
        np.testing.assert_array_equal(entity.state.p_pos, position)
    return rewards


# ---------------------------------------------------------------- registry and API


def test_registry_names_and_errors():
    assert list(SCENARIOS) == NAMES
    # Every scenario and mpe2 id is registered by name, each with a description.
    assert set(list_envs()) >= {*NAMES, *mpe2_env_ids()} and "simple_spread_v4" in list_envs()
    assert all(isinstance(text, str) and text for text in list_envs().values())
    with pytest.raises(ValueError, match="spread-3a"):
        make_env("spread-4a")
    with pytest.raises(ValueError, match="n_agents"):
        make_env("spread-3a", n_agents=4)
    assert len(make_env("spread-3a", n_agents=3, n_obstacles=0).world.landmarks) == 3
    assert isinstance(make_env("predator-prey"), PredatorPreyEnv)
    assert isinstance(make_env("spread-9a"), SpreadEnv)
    assert isinstance(make_env("tunnel"), TunnelEnv)
    assert isinstance(make_env("simple-tunnel-6a"), SimpleTunnelEnv)


@pytest.mark.parametrize("name", NAMES)
def test_defaults_from_spec(name):
    env = make_env(name)
    env.reset(seed=0)
    sc = env.unwrapped.scenario
    assert env.max_cycles == 100 and env.continuous_actions
    expected_type = "individual" if name.startswith("simple-tunnel") else "team"
    assert env.unwrapped.reward_type == expected_type == env.reward_type
    for agent in env.possible_agents:
        space = env.action_space(agent)
        assert space.shape == (5,) and np.all(space.low == 0) and np.all(space.high == 1)
    if name == "predator-prey":
        assert env.possible_agents == ["predator_0", "predator_1", "predator_2"]
        assert [(a.size, a.accel, a.max_speed) for a in sc.prey] == [(0.05, 4.0, 1.3)]
        assert {(a.size, a.accel, a.max_speed) for a in sc.predators} == {(0.075, 3.0, 1.0)}
        assert [o.size for o in sc.obstacles] == [0.2, 0.2]
        assert np.all(np.abs([o.state.p_pos for o in sc.obstacles]) <= 0.9)
    else:
        n_agents = int(name[-2]) if name[-1] == "a" else 3
        assert len(env.possible_agents) == n_agents == len(sc.targets)
        assert {(a.size, a.accel, a.max_speed) for a in sc.agents} == {(0.1, 4.0, 1.3)}
        assert {(t.size, t.collide) for t in sc.targets} == {(0.05, False)}
    if name.startswith("spread"):
        assert [o.size for o in sc.obstacles] == [0.1] * {3: 2, 6: 3, 9: 5}[len(sc.agents)]


@pytest.mark.parametrize("name", NAMES)
def test_pettingzoo_parallel_api(name):
    parallel_api_test(make_env(name), num_cycles=120)
    parallel_seed_test(lambda: make_env(name))


@pytest.mark.parametrize("name", NAMES)
def test_seeding(name):
    env = make_env(name)
    first, _ = env.reset(seed=1)
    again, _ = make_env(name).reset(seed=1)
    other, _ = env.reset(seed=2)
    for agent in env.possible_agents:
        np.testing.assert_array_equal(first[agent], again[agent])
    changed = any(not np.array_equal(first[agent], other[agent]) for agent in env.possible_agents)
    # The tunnels start from the same fixed layout whatever the seed (as in the paper); the others are random.
    assert changed == (name in RANDOM_LAYOUT)


def test_episode_length_state_and_errors():
    env = make_env("spread-3a", max_cycles=5)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(env.state(), np.concatenate([obs[a] for a in env.possible_agents]))
    assert env.state_space.shape == env.state().shape
    with pytest.raises(ValueError, match="agent_2"):
        env.step({"agent_0": NOOP, "agent_1": NOOP})
    with pytest.raises(ValueError, match="shape"):
        env.step({agent: np.zeros(4) for agent in env.agents})
    for _ in range(4):
        _, _, terminations, truncations, _ = env.step(noop_actions(env))
        assert not any(terminations.values()) and not any(truncations.values())
    _, _, _, truncations, _ = env.step(noop_actions(env))
    assert all(truncations.values()) and env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})
    for bad in ({"n_agents": 0}, {"obstacle_size": -0.1}, {"max_cycles": 0}, {"render_mode": "ansi"}):
        with pytest.raises(ValueError):
            make_env("spread-3a", **bad)
    with pytest.raises(ValueError, match="prey_policy"):
        make_env("predator-prey", prey_policy="flee")


def test_discrete_actions():
    env = make_env("spread-3a", continuous_actions=False)
    env.reset(seed=0)
    agent = env.world.agents[0]
    start = agent.state.p_pos.copy()
    for _ in range(3):
        env.step({name: 4 if name == "agent_0" else 0 for name in env.agents})  # 4 = up
    assert agent.state.p_pos[1] > start[1] + 0.05
    with pytest.raises(ValueError, match="Discrete"):
        env.step(dict.fromkeys(env.agents, 5))


@pytest.mark.parametrize("name", NAMES)
def test_render_rgb_array(name):
    env = make_env(name, render_mode="rgb_array")
    env.reset(seed=0)
    image = env.render()
    assert image.shape == (600, 600, 3) and image.dtype == np.uint8
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 4
    env.close()


def test_render_human(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = make_env("simple-tunnel-3a", render_mode="human", max_cycles=2)
    env.metadata = {**env.metadata, "render_fps": 1000}
    env.reset(seed=0)
    assert env.step(noop_actions(env))[0]
    env.close()


def test_contact_forces_match_mpe():
    env = make_env("spread-9a")
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for agent in env.world.agents:
        agent.state.p_pos = rng.uniform(-0.4, 0.4, 2)  # crowd them: many overlaps
    ours = env.world.apply_environment_force([None] * len(env.world.entities))
    mpe = World.apply_environment_force(env.world, [None] * len(env.world.entities))
    for a, b in zip(ours, mpe, strict=True):
        assert (a is None) == (b is None)
        if a is not None:
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------- rewards on hand-placed states


def test_spread_reward_and_exact_collisions():
    env = make_env("spread-3a")
    env.reset(seed=0)
    sc = env.unwrapped.scenario
    a0, a1, a2 = sc.agents
    (t0, t1, t2), (o0, o1) = sc.targets, sc.obstacles
    put(t0, -0.5, 0.5), put(t1, 0.5, 0.5), put(t2, 0.0, -0.8)
    put(o0, 0.8, -0.8), put(o1, -0.8, -0.8)
    # No contacts: a0 sits on t0, a1 is nearest to both t1 and t2.
    put(a0, -0.5, 0.5), put(a1, 0.5, 0.2), put(a2, -0.9, 0.9)
    expected = -(0.0 + 0.3 + np.hypot(0.5, 1.0))
    rewards = step_in_place(env)
    assert set(rewards) == set(env.possible_agents)
    np.testing.assert_allclose(list(rewards.values()), [expected] * 3)
    # Agent-agent: radii sum 0.2; overlapping just below it, not at or above it.
    for gap, collisions in [(0.2 - 1e-6, 1), (0.2, 0), (0.2 + 1e-6, 0)]:
        env.reset(seed=0)
        put(t0, -0.5, 0.5), put(t1, 0.5, 0.5), put(t2, 0.0, -0.8), put(o0, 0.8, -0.8), put(o1, -0.8, -0.8)
        put(a0, -0.5, 0.5), put(a1, 0.5, 0.2), put(a2, -0.5 + gap, 0.5)
        assert sc.collisions() == collisions
        expected = -(0.0 + 0.3 + np.hypot(0.5, 1.0)) - collisions
        np.testing.assert_allclose(step_in_place(env)["agent_0"], expected)
    # Agent-obstacle (radii sum 0.2) and agent-agent at once: 2 collisions.
    env.reset(seed=0)
    put(t0, -0.5, 0.5), put(t1, 0.5, 0.5), put(t2, 0.0, -0.8), put(o0, 0.8, -0.8), put(o1, -0.8, -0.8)
    put(a0, 0.8, -0.61), put(a1, 0.5, 0.2), put(a2, 0.5, 0.35)
    assert sc.collisions() == 2
    nearest = np.hypot(1.0, 0.15) + 0.15 + np.hypot(0.8, 0.19)  # t0 <- a2, t1 <- a2, t2 <- a0
    np.testing.assert_allclose(step_in_place(env)["agent_2"], -nearest - 2)


def test_spread_reset_places_entities_clear():
    for seed in range(20):
        env = make_env("spread-9a")
        env.reset(seed=seed)
        sc = env.unwrapped.scenario
        assert sc.collisions() == 0
        for target in sc.targets:
            for obstacle in sc.obstacles:
                assert np.linalg.norm(target.state.p_pos - obstacle.state.p_pos) >= 0.2
        assert np.all(np.abs([e.state.p_pos for e in env.world.entities]) <= 1.0)


def test_simple_tunnel_agent_i_pursues_target_i():
    env = make_env("simple-tunnel-3a")
    obs, _ = env.reset(seed=0)
    sc = env.unwrapped.scenario
    starts, targets = sc.start_positions(), sc.target_positions()
    for i in range(3):
        # Own target at the other end, same x; the observation holds it right after velocity and position.
        np.testing.assert_allclose(targets[i], starts[i] * [1, -1])
        np.testing.assert_allclose(obs[f"agent_{i}"][4:6], targets[i] - starts[i])
    base = step_in_place(env)
    for i in range(3):
        np.testing.assert_allclose(base[f"agent_{i}"], -np.linalg.norm(targets[i] - starts[i]))
    for moved in range(3):
        env.reset(seed=0)
        put(sc.targets[moved], 0.0, 0.0)
        rewards = step_in_place(env)
        for i in range(3):
            if i == moved:
                np.testing.assert_allclose(rewards[f"agent_{i}"], -np.linalg.norm(starts[i]))
            else:
                assert rewards[f"agent_{i}"] == base[f"agent_{i}"]
    # An agent standing on its own target scores 0, on someone else's it does not.
    env.reset(seed=0)
    put(sc.agents[1], *targets[1])
    assert step_in_place(env)["agent_1"] == 0.0
    env.reset(seed=0)
    put(sc.agents[1], *targets[0])
    assert step_in_place(env)["agent_1"] < -1.0


def test_simple_tunnel_collision_penalties():
    env = make_env("simple-tunnel-3a")
    env.reset(seed=0)
    sc = env.unwrapped.scenario
    a0, a1, a2 = sc.agents
    # a0 overlaps the left wall (inner face x = -1.1, radius 0.1) and a1; a2 touches nothing.
    put(a0, -1.05, 0.95), put(a1, -0.9, 0.95), put(a2, 0.0, -0.5)
    rewards = step_in_place(env)
    targets = sc.target_positions()
    np.testing.assert_allclose(rewards["agent_0"], -np.linalg.norm([-1.05, 0.95] - targets[0]) - 2)
    np.testing.assert_allclose(rewards["agent_1"], -np.linalg.norm([-0.9, 0.95] - targets[1]) - 1)
    np.testing.assert_allclose(rewards["agent_2"], -np.linalg.norm([0.0, -0.5] - targets[2]))
    # Obstacle at (1, 0), radius 0.8: radii sum 0.9.
    env.reset(seed=0)
    put(a2, 0.1 - 1e-6, 0.0)
    assert sc.collisions()[2] == 0
    put(a2, 0.1 + 1e-6, 0.0)
    assert sc.collisions()[2] == 1


def test_predator_prey_rewards():
    env = make_env("predator-prey")
    env.reset(seed=0)
    sc = env.unwrapped.scenario
    (p0, p1, p2), (prey,), (o0, o1) = sc.predators, sc.prey, sc.obstacles
    assert "prey_0" not in env.possible_agents

    def layout(**moves):
        env.reset(seed=0)
        spots = {"p0": (-0.6, 0.6), "p1": (0.6, 0.6), "p2": (0.6, -0.6), "prey": (0.0, 0.0)}
        spots.update({"o0": (-0.6, -0.6), "o1": (0.9, 0.0)}, **moves)
        for entity, key in [(p0, "p0"), (p1, "p1"), (p2, "p2"), (prey, "prey"), (o0, "o0"), (o1, "o1")]:
            put(entity, *spots[key])
        return step_in_place(env)

    assert set(layout().values()) == {0.0}
    assert set(layout(p0=(0.12, 0.0)).values()) == {10.0}  # contact: 0.12 < 0.075 + 0.05
    assert set(layout(p0=(0.125, 0.0)).values()) == {0.0}  # exactly touching is no contact
    assert set(layout(p0=(0.12, 0.0), p1=(-0.12, 0.0)).values()) == {20.0}
    assert set(layout(p1=(-0.6, 0.74)).values()) == {-1.0}  # predator-predator: 0.14 < 0.075 + 0.075
    assert set(layout(p2=(-0.6, -0.33)).values()) == {-1.0}  # predator-obstacle: 0.27 < 0.275
    assert set(layout(p0=(0.12, 0.0), p1=(-0.6, -0.33), p2=(0.9, 0.2)).values()) == {8.0}


def test_prey_policies():
    def prey_path(policy, seed=0, steps=20):
        env = make_env("predator-prey", prey_policy=policy)
        env.reset(seed=seed)
        path = []
        for _ in range(steps):
            env.step(noop_actions(env))
            path.append(env.unwrapped.scenario.prey[0].state.p_pos.copy())
        return np.array(path)

    np.testing.assert_array_equal(prey_path("random"), prey_path("random"))
    assert not np.array_equal(prey_path("random"), prey_path("random", seed=1))
    seen = []

    def go_right(obs):
        seen.append(obs)
        return np.array([0.0, 0.0, 1.0, 0.0, 0.0])

    path = prey_path(go_right)
    assert seen[0].shape == (14,) and seen[0].dtype == np.float32  # vel, pos, 2 obstacles, 3 predators
    assert path[-1][0] > path[0][0] + 1.0 and abs(path[-1][1] - path[0][1]) < 0.2
    with pytest.raises(ValueError, match="shape"):
        prey_path(lambda obs: np.zeros(3))
    # Escape: the prey moves away from the nearest predator.
    env = make_env("predator-prey", prey_policy="escape")
    env.reset(seed=0)
    sc = env.unwrapped.scenario
    spots = [(-0.3, 0), (-0.9, 0.9), (-0.9, -0.9), (0, 0), (0.5, 0.8), (0.5, -0.8)]
    for entity, spot in zip([*sc.predators, *sc.prey, *sc.obstacles], spots, strict=True):
        put(entity, *spot)
    for _ in range(5):
        env.step(noop_actions(env))
    assert sc.prey[0].state.p_pos[0] > 0.2 and abs(sc.prey[0].state.p_pos[1]) < 0.05


# ---------------------------------------------------------------- geometry


@pytest.mark.parametrize("name", FIXED_LAYOUT)
def test_tunnel_gap_where_spec_puts_it(name):
    env = make_env(name)
    env.reset(seed=0)
    sc = env.unwrapped.scenario
    np.testing.assert_allclose([o.state.p_pos for o in sc.obstacles], [[-1.0, 0.0], [1.0, 0.0]])
    assert [o.size for o in sc.obstacles] == [0.8, 0.8]
    assert sc.gap_width == pytest.approx(0.4)
    if name == "tunnel":
        np.testing.assert_allclose(sc.start_positions(), [[-0.9, -0.9], [0.0, -0.9], [0.9, -0.9]])
        np.testing.assert_allclose(sc.target_positions(), [[-0.9, 0.9], [0.0, 0.9], [0.9, 0.9]])
    else:
        ends = np.array(sc.start_positions())[:, 1]
        assert set(ends) == {-0.9, 0.9}  # agents at both ends
        np.testing.assert_allclose(np.array(sc.target_positions())[:, 1], -ends)
        assert env.world.bounds.tolist() == [1.1, 1.1]


def drive(env, agent_index, action, steps):
    """Push one agent with a constant action, the others idle; return its path."""
    name = env.possible_agents[agent_index]
    path = []
    for _ in range(steps):
        env.step({agent: action if agent == name else NOOP for agent in env.agents})
        path.append(env.world.agents[agent_index].state.p_pos.copy())
    return np.array(path)


@pytest.mark.parametrize("name", FIXED_LAYOUT)
def test_tunnel_obstacles_are_solid_and_the_gap_is_open(name):
    env = make_env(name)
    sc = env.unwrapped.scenario
    if name == "tunnel":  # (in simple tunnel, x = -1 is against the wall)
        # Straight at the left obstacle's centre from below: it bounces off (soft contact: about 0.25 deep at most).
        env.reset(seed=0)
        put(env.world.agents[0], -1.0, -0.95)
        path = drive(env, 0, UP, 60)
        depth = 0.9 - np.min(np.linalg.norm(path - [-1.0, 0.0], axis=1))
        assert path[:, 1].max() < -0.55 and depth < 0.3
    # Sideways from the middle of the gap straight at either obstacle's centre.
    for side, action in [(1.0, [0, 0, 1, 0, 0]), (-1.0, [0, 1, 0, 0, 0])]:
        env.reset(seed=0)
        put(env.world.agents[0], 0.0, 0.0)
        path = drive(env, 0, np.array(action, dtype=np.float32), 60)
        depth = 0.9 - np.min(np.linalg.norm(path - [side, 0.0], axis=1))
        assert np.abs(path[:, 0]).max() < 0.45 and depth < 0.3
    # Straight up through the gap from the middle: the far side, without touching an obstacle.
    env.reset(seed=0)
    put(env.world.agents[0], 0.0, -0.9)
    corners = [(-0.9, -0.9), (0.9, -0.9), (-0.9, 0.9), (0.9, 0.9), (-0.55, 0.95)]  # out of the way
    for other, spot in zip(env.world.agents[1:], corners, strict=False):
        put(other, *spot)
    path, hits = [], 0
    for _ in range(20):
        env.step({agent: UP if agent == env.possible_agents[0] else NOOP for agent in env.agents})
        path.append(env.world.agents[0].state.p_pos.copy())
        hits += int(np.any(np.linalg.norm(np.array([o.state.p_pos for o in sc.obstacles]) - path[-1], axis=1) < 0.9))
    assert path[-1][1] > 0.8 and hits == 0


def test_simple_tunnel_walls_keep_agents_inside():
    env = make_env("simple-tunnel-3a")
    pushes = {
        "down": ((0.0, -0.9), [0, 0, 0, 1, 0]),
        "up": ((0.0, 0.9), [0, 0, 0, 0, 1]),
        "left": ((-0.9, 0.95), [0, 1, 0, 0, 0]),
        "right": ((0.9, -0.95), [0, 0, 1, 0, 0]),
        "corner": ((-0.9, -0.95), [0, 1, 0, 1, 0]),
    }
    for start, action in pushes.values():
        env.reset(seed=0)
        for other, spot in zip(env.world.agents[1:], [(0.5, 0.0), (-0.5, 0.0)], strict=True):
            put(other, *spot)  # out of the way, in the gap
        put(env.world.agents[0], *start)
        path = drive(env, 0, np.array(action, dtype=np.float32), 80)
        assert np.all(np.abs(path) <= 1.1 + 1e-12)  # the centre never crosses a wall
        assert np.abs(path).max() > 1.0  # it did reach the wall (penetration is soft)
    # Walls also hold when an agent is hit by another agent.
    env.reset(seed=0)
    put(env.world.agents[0], 0.0, -1.0)
    put(env.world.agents[1], 0.0, -0.6)
    path = drive(env, 1, np.array([0, 0, 0, 1, 0], dtype=np.float32), 40)
    assert np.all(np.abs(path) <= 1.1) and abs(env.world.agents[0].state.p_pos[1]) <= 1.1


# ---------------------------------------------------------------- scripted controller vs random actions


def steer(pos, vel, goal, gain=3.0, damping=1.0):
    """A PD step towards ``goal`` as an MPE action [no-op, left, right, down, up]."""
    push = gain * (goal - pos) - damping * vel
    return np.clip([0.0, -push[0], push[0], -push[1], push[1]], 0.0, 1.0).astype(np.float32)


def nearest_free_targets(agents, targets):
    """Greedy assignment: repeatedly match the closest free (agent, target) pair."""
    dist = np.linalg.norm(agents[:, None] - targets[None], axis=-1)
    goal = np.zeros(len(agents), dtype=int)
    for _ in range(len(agents)):
        a, t = np.unravel_index(np.argmin(dist), dist.shape)
        goal[a], dist[a, :], dist[:, t] = t, np.inf, np.inf
    return goal


def tunnel_waypoint(pos, goal, lane):
    """Head for the gap entrance, go up (or down) the lane ``x = lane`` through it, then for the goal."""
    side = np.sign(goal[1])
    progress = side * pos[1]  # < 0 before the tunnel, > 0 after it
    if progress >= 0.35:
        return goal
    if progress < -0.75:
        return np.array([lane, -side * 0.45])
    return np.array([lane, pos[1] + side * 0.5])


def episode_return(name, scripted, seed):
    env = make_env(name)
    env.reset(seed=seed)
    for space in env.action_spaces.values():
        space.seed(seed)
    sc = env.unwrapped.scenario
    targets = np.array([t.state.p_pos for t in sc.targets])
    starts = np.array([a.state.p_pos for a in sc.agents])
    goals = nearest_free_targets(starts, targets) if name.startswith("spread") else np.arange(len(sc.agents))
    total = 0.0
    while env.agents:
        if scripted:
            actions = {}
            for i, agent in enumerate(sc.agents):
                goal = targets[goals[i]]
                if "tunnel" in name:  # simple tunnel: up-goers keep left of down-goers
                    goal = tunnel_waypoint(agent.state.p_pos, goal, 0.0 if name == "tunnel" else -0.1 * np.sign(goal[1]))
                actions[agent.name] = steer(agent.state.p_pos, agent.state.p_vel, goal)
        else:
            actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        _, rewards, *_ = env.step(actions)
        total += float(np.mean(list(rewards.values())))  # team: the shared reward; individual: the agents' mean
    return total


@pytest.mark.parametrize("name", ["spread-3a", "tunnel", "simple-tunnel-3a"])
def test_scripted_controller_beats_random(name):
    scripted = np.mean([episode_return(name, True, seed) for seed in range(3)])
    random = np.mean([episode_return(name, False, seed) for seed in range(3)])
    print(f"{name}: scripted {scripted:.1f}, random {random:.1f} (mean episode return, 3 episodes)")
    assert scripted > random + 0.5 * abs(random)
