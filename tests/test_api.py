"""SB3's API and the package's layering: policy save/load, set_env, seeding, load(force_reset=False), env copies."""

import subprocess
import sys

import numpy as np
import pytest
import torch as th
from conftest import ALGOS, POLICIES, TINY, for_policy, spread, tag, team_spread
from toy_envs import ToyEnv

from sb3_marl import FACMAC, MADDPG, MATD3
from sb3_marl.common.buffers import MultiAgentReplayBuffer
from sb3_marl.envs import make_env, make_vec_env

SEQUENCE_TINY = {**TINY, "policy_kwargs": {"net_arch": [16], "hidden_size": 8, "n_heads": 2, "ff_dim": 16}}


def tiny(policy: str) -> dict:
    return dict(TINY) if policy == "MlpPolicy" else {**for_policy(policy, SEQUENCE_TINY), "seq_len": 3}


def test_common_imports_no_scenario_and_no_mpe2():
    code = (
        "import sys, sb3_marl.common.off_policy_algorithm, sb3_marl.common.env_util; "
        "print(sorted(m for m in sys.modules if m.startswith(('mpe2', 'sb3_marl.envs'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("policy", POLICIES)
@pytest.mark.parametrize("algo", [*ALGOS, FACMAC])
def test_policy_save_load(tmp_path, algo, policy):
    # SB3's test_save_load_policy: the policy alone saves and loads, and predicts the same actions.
    env = make_vec_env(team_spread, n_copies=2, seed=0)
    model = algo(policy, env, seed=0, **tiny(policy)).learn(60)
    obs = env.reset()
    expected, _ = model.predict(obs, deterministic=True)
    policy_class = type(model.policy)
    model.policy.save(tmp_path / "policy.pkl")
    loaded = policy_class.load(tmp_path / "policy.pkl")
    actions, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(actions, expected)
    for key, value in model.policy.state_dict().items():
        th.testing.assert_close(loaded.state_dict()[key], value, rtol=0, atol=0)
    # SB3's policy call: (n_agents, batch, obs_dim) -> scaled actions (a sequence actor reads it as an episode start)
    obs_tensor = th.as_tensor(obs).view(2, 3, -1).transpose(0, 1)
    scaled = loaded(obs_tensor)
    assert scaled.shape == (3, 2, 5) and scaled.abs().max() <= 1.0
    th.testing.assert_close(scaled, model.policy(obs_tensor), rtol=0, atol=0)
    if policy == "MlpPolicy":
        th.testing.assert_close(scaled, model.actor(obs_tensor), rtol=0, atol=0)
    else:  # the first step of an episode: the same as predict with a fresh state
        first, _ = model.policy.actor_outputs(obs, None, np.ones(6, dtype=bool))
        np.testing.assert_allclose(scaled.transpose(0, 1).detach().numpy(), first, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("policy", ["MlpPolicy", "LstmPolicy"])
@pytest.mark.parametrize("n_copies", [1, 3])
def test_set_env_with_another_number_of_copies(policy, n_copies):
    model = MADDPG(policy, make_vec_env(spread, n_copies=2, seed=0), seed=0, **tiny(policy)).learn(120)
    buffer = model.replay_buffer
    stored = {name: getattr(buffer, name)[: buffer.pos].swapaxes(0, 1).reshape(-1, *getattr(buffer, name).shape[2:])
              for name in buffer.array_names}
    with pytest.warns(UserWarning, match="dropped") if 120 % n_copies else _no_warning():
        model.set_env(make_vec_env(spread, n_copies=n_copies, seed=1))
    assert model.n_copies == n_copies and model.n_slots == 3 * n_copies and buffer.n_copies == n_copies
    # Every stored transition is still there (but the oldest that an even split drops), in each copy's order.
    kept = buffer.size() * n_copies
    assert kept == 120 - 120 % n_copies and 500_000 - n_copies < buffer.buffer_size * n_copies <= 500_000
    for name, before in stored.items():
        after = getattr(buffer, name)[: buffer.pos].swapaxes(0, 1).reshape(-1, *before.shape[1:])
        if name == "episode_starts":
            # No window reaches across a re-laid column's start or the junction of two old copies' steps
            # (rows 0 and 60 of the one column holding both old copies); the other starts are the episodes'.
            junctions = np.arange(0, kept, buffer.size())
            if n_copies == 1:
                junctions = np.array([0, 60])
            assert after[junctions].all()
            after[junctions], before[len(before) - kept :][junctions] = False, False
        np.testing.assert_array_equal(after, before[len(before) - kept :])
    model.learn(60, reset_num_timesteps=False)
    assert model.num_timesteps == 180 and buffer.size() * n_copies == kept + 60


class _no_warning:
    def __enter__(self):
        import warnings

        self._catch = warnings.catch_warnings()
        self._catch.__enter__()
        warnings.simplefilter("error")

    def __exit__(self, *args):
        self._catch.__exit__(*args)


def test_copies_of_one_env_object_differ_without_a_seed():
    env = make_vec_env(make_env("spread-3a"), n_copies=2)
    obs = env.reset().reshape(2, 3, -1)
    assert not np.array_equal(obs[0], obs[1])
    # with a seed, the copies are seeded seed, seed + 1: reproducible and still different
    first, second = (make_vec_env(make_env("spread-3a"), n_copies=2, seed=4).reset() for _ in range(2))
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first.reshape(2, 3, -1)[0], first.reshape(2, 3, -1)[1])


def test_load_without_reset_continues_with_the_saved_state(tmp_path):
    env = make_vec_env(lambda: ToyEnv(max_steps=7), seed=0)
    model = MADDPG("MlpPolicy", env, seed=0, **TINY).learn(10)  # mid-episode: step 3 of 7
    model.save(tmp_path / "model")
    saved_obs, saved_state = model._last_obs.copy(), model._last_state.copy()
    other_env = make_vec_env(lambda: ToyEnv(max_steps=7), seed=5)
    other_env.reset()
    loaded = MADDPG.load(tmp_path / "model", env=other_env, force_reset=False)
    np.testing.assert_array_equal(loaded._last_obs, saved_obs)
    np.testing.assert_array_equal(loaded._last_state, saved_state)
    loaded.learn(1, reset_num_timesteps=False)
    # The first stored transition pairs the saved observation with the saved state (ToyEnv: state ends with t).
    buffer = loaded.replay_buffer
    np.testing.assert_array_equal(buffer.observations[0, 0], saved_obs.reshape(2, -1))
    np.testing.assert_array_equal(buffer.states[0, 0], saved_state[0])


@pytest.mark.parametrize("policy", ["MlpPolicy", "LstmPolicy"])
def test_randomness_is_the_models_own(policy):
    def run(draw_between_steps: bool):
        model = MATD3(policy, make_vec_env(spread, seed=0), seed=0, **{**tiny(policy), "learning_starts": 30})

        def interfere(_locals, _globals):
            if draw_between_steps:
                np.random.random(7)  # another part of the process draws from numpy's global generator
            return True

        model.learn(90, callback=interfere)
        return model

    quiet, busy = run(False), run(True)
    for key, value in quiet.policy.state_dict().items():
        th.testing.assert_close(busy.policy.state_dict()[key], value, rtol=0, atol=0)
    np.testing.assert_array_equal(quiet.replay_buffer.actions, busy.replay_buffer.actions)


def test_predict_is_deterministic_either_way():
    model = MADDPG("MlpPolicy", spread(), seed=0, **TINY)
    obs = make_vec_env(spread, seed=0).reset()
    np.testing.assert_array_equal(model.predict(obs, deterministic=False)[0], model.predict(obs, deterministic=True)[0])


@pytest.mark.parametrize("team_reward", ["sum", "mean"])
def test_facmac_builds_the_team_reward(team_reward):
    # mpe2 spread with local_ratio 0.5 gives each agent its own collision penalty
    env = make_vec_env(spread, n_copies=2, seed=0)
    rewards = []

    def record(_locals, _globals):
        rewards.append(_locals["rewards"].reshape(2, 3).copy())
        return True

    model = FACMAC("MlpPolicy", env, team_reward=team_reward, seed=0, **TINY).learn(100, callback=record)
    assert model._n_updates > 0 and np.isfinite(model.logger.name_to_value["train/critic_loss"])
    team = np.stack(rewards).sum(axis=2) if team_reward == "sum" else np.stack(rewards).mean(axis=2)
    stored = model.replay_buffer.rewards[:50]  # (steps, copies, agents): the team reward for every agent
    np.testing.assert_allclose(stored, np.repeat(team[:, :, None], 3, axis=2), rtol=1e-6)
    # an env that declares individual rewards is accepted once the team reward is built from them
    FACMAC("MlpPolicy", "simple-tunnel-3a", team_reward=team_reward, **TINY)


def test_facmac_refusal_names_the_option():
    with pytest.raises(ValueError, match='team_reward="sum"'):
        FACMAC("MlpPolicy", "simple-tunnel-3a")
    with pytest.raises(ValueError, match="team_reward must be one of"):
        FACMAC("MlpPolicy", team_spread(), team_reward="max")


def test_buffer_sample_refuses_a_normalizing_env():
    model = MADDPG("MlpPolicy", spread(), seed=0, **TINY).learn(60)
    with pytest.raises(TypeError, match="only a MultiAgentVecNormalize"):
        model.replay_buffer.sample(4, env=model.env)
    with pytest.raises(ValueError, match="batch_size must be at least 1"):
        model.replay_buffer.sample(0)
    with pytest.raises(ValueError, match="buffer_size.*at least 1"):
        MultiAgentReplayBuffer(0, model.observation_space, model.action_space, layout=model.agent_layout)


def test_render_mode_is_the_envs_own():
    env = make_vec_env("spread-3a", env_kwargs={"render_mode": "rgb_array"}, seed=0)
    env.reset()
    assert env.render().ndim == 3 and env.render("rgb_array").ndim == 3
    with pytest.raises(ValueError, match="fix their render mode.*render_mode='human'"):
        env.render("human")


def test_env_is_wrapped_tells_the_truth():
    from pettingzoo.utils.wrappers import BaseParallelWrapper
    from stable_baselines3.common.monitor import Monitor

    env = make_vec_env(lambda: BaseParallelWrapper(ToyEnv()), n_copies=2)
    assert env.env_is_wrapped(Monitor) == [False] * 4
    assert env.env_is_wrapped(BaseParallelWrapper) == [True] * 4
    assert make_vec_env(tag).env_is_wrapped(BaseParallelWrapper, indices=[0]) == [False]


def test_policy_kwargs_cannot_override_the_algorithm():
    with pytest.raises(ValueError, match="critic_input.*set by the algorithm"):
        MADDPG("MlpPolicy", spread(), policy_kwargs={"critic_input": "own"})


# What each layer may import from the package (docs/architecture.md, "Rules"): imports flow one way.
ALLOWED_IMPORTS = {
    "common": {"common"},
    "envs": {"common", "envs"},
    "matd3": {"common", "matd3"},
    "maddpg": {"common", "matd3", "maddpg"},
    "maddpg_l": {"common", "matd3", "maddpg_l"},
    "iddpg": {"common", "matd3", "iddpg"},
    "facmac": {"common", "matd3", "facmac"},
    "zoo": {"", "common", "envs", "zoo", "matd3", "maddpg", "maddpg_l", "iddpg", "facmac"},
    "study": {"", "common", "envs", "zoo", "study", "matd3", "maddpg", "maddpg_l", "iddpg", "facmac"},
}


def test_imports_flow_one_way():
    import ast
    from pathlib import Path

    import sb3_marl

    root = Path(sb3_marl.__file__).parent
    packages = {path.relative_to(root).parts[0] for path in root.glob("*/**/*.py")}
    undeclared = sorted(packages - set(ALLOWED_IMPORTS))
    assert not undeclared, (
        f"sb3_marl's packages {undeclared} are not in tests/test_api.py's ALLOWED_IMPORTS: declare there which of "
        "sb3_marl's packages each may import (an algorithm: common, matd3 and itself), as the others are."
    )
    broken = []
    for path in root.rglob("*.py"):
        parts = path.relative_to(root).parts
        if len(parts) == 1:
            continue  # the package's __init__ and the entry-point shims sit on top of everything
        layer = parts[0]
        for node in ast.walk(ast.parse(path.read_text())):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            names += [alias.name for alias in node.names] if isinstance(node, ast.Import) else []
            for name in names:
                if name == "sb3_marl" or name.startswith("sb3_marl."):
                    target = name.split(".")[1] if "." in name else ""
                    if target not in ALLOWED_IMPORTS[layer]:
                        broken.append(f"{path.relative_to(root)} imports {name}")
    assert broken == []


def test_the_architecture_page_lists_every_module():
    """docs/architecture.md's layout: every file it names exists, and every module of the package is named."""
    import re
    from pathlib import Path

    import sb3_marl

    root = Path(sb3_marl.__file__).parent
    page = (root.parent / "docs" / "architecture.md").read_text()
    block = page.split("## Layers", 1)[1].split("```")[1]
    listed, folders = set(), []  # folders: (indent, path) of the enclosing folders
    for line in block.splitlines():
        entry = line.split("#", 1)[0]
        if not entry.strip() or entry.strip() == "sb3_marl/":
            continue
        indent = len(entry) - len(entry.lstrip())
        folders = [(i, f) for i, f in folders if i < indent]
        name = entry.strip()
        assert re.fullmatch(r"[\w.]+/?", name), f"one name per line in the layout, got {name!r}"
        path = "/".join([f for _, f in folders] + [name.rstrip("/")])
        if name.endswith("/"):
            folders.append((indent, name.rstrip("/")))
            assert (root / path).is_dir(), f"the layout lists {path}/, which is not in the package"
        else:
            assert (root / path).is_file(), f"the layout lists {path}, which is not in the package"
            listed.add(path)
    modules = {str(path.relative_to(root)) for path in root.rglob("*.py")}
    assert sorted(modules - listed) == [], "modules missing from docs/architecture.md's layout"


def test_the_two_action_masks_have_a_name_each():
    """The env's action entries (``entry_mask``) and the critics' ``act_width`` (``width_mask``), each its own name."""
    model = MADDPG("MlpPolicy", tag(), **TINY)
    layout = model.agent_layout
    assert model.policy.entry_mask.shape == (layout.n_agents, layout.max_act_dim)
    assert model.policy.action_head.width_mask.shape == (layout.n_agents, 1, layout.act_width)
    assert not hasattr(model.policy, "action_mask") and not hasattr(layout, "action_mask")  # the ambiguous old name
