"""MultiAgentVecNormalize: per-agent statistics, raw storage read normalised, saved with the model, frozen at evaluation."""

import numpy as np
import pytest
import torch as th
from conftest import TINY, spread, tag, team_spread
from toy_envs import ToyEnv

from sb3_marl import FACMAC, MADDPG, MATD3, MultiAgentVecNormalize, evaluate_policy
from sb3_marl.common.callbacks import MultiAgentEvalCallback
from sb3_marl.envs import make_vec_env
from sb3_marl.train import train


def random_steps(env, steps: int, seed: int = 0) -> list[np.ndarray]:
    """Step with uniform random actions; every raw observation the env gave, reset's included."""
    rng = np.random.default_rng(seed)
    seen = [env.reset()]
    raw = [env.get_original_obs()]
    for _ in range(steps):
        low, high = env.action_space.low, env.action_space.high
        seen.append(env.step(rng.uniform(low, high, size=(env.num_envs, *env.action_space.shape)).astype(np.float32))[0])
        raw.append(env.get_original_obs())
    return raw


def test_statistics_are_per_agent_and_padding_stays_zero():
    # mpe2's tag: adversaries see 16 values, the good agent 14 (padded to 16)
    env = MultiAgentVecNormalize(make_vec_env(tag, n_copies=2, seed=0))
    raw = np.stack(random_steps(env, 60)).reshape(-1, env.n_agents, env.layout.max_obs_dim)
    np.testing.assert_allclose(env.obs_rms.mean, raw.mean(axis=0), atol=1e-4)
    np.testing.assert_allclose(env.obs_rms.var, raw.var(axis=0), rtol=1e-3, atol=1e-4)
    assert not np.allclose(env.obs_rms.mean[0], env.obs_rms.mean[-1])  # each agent its own statistics
    good = env.n_agents - 1
    last = env.normalize_obs(env.get_original_obs()).reshape(2, env.n_agents, -1)
    assert np.all(last[:, good, 14:] == 0.0)  # the padding
    assert np.abs(last).max() <= env.clip_obs
    np.testing.assert_allclose(env.get_state(), env.normalize_state(env.get_original_state()))


def test_rewards_share_one_scale_and_infos_keep_the_raw_terminal_observation():
    env = MultiAgentVecNormalize(make_vec_env(spread, n_copies=2, seed=0), gamma=0.9)
    env.reset()
    actions = np.zeros((env.num_envs, *env.action_space.shape), dtype=np.float32)
    for _ in range(25):  # one episode: its last step ends both copies
        _, rewards, dones, infos = env.step(actions)
        scale = np.sqrt(env.ret_rms.var + env.epsilon)
        np.testing.assert_allclose(rewards, np.clip(env.get_original_reward() / scale, -10, 10), rtol=1e-5)
    assert dones.all()
    terminal = np.stack([info["terminal_observation"] for info in infos])
    assert not np.allclose(env.normalize_obs(terminal), terminal)  # the env's, not normalised
    np.testing.assert_array_equal(env.returns, 0.0)  # the discounted returns restart with the episodes


def _samples(buffer, env, seed: int = 7):
    """Two samples of the same positions: as stored, and read with env's statistics."""
    buffer.rng = np.random.default_rng(seed)
    stored = buffer.sample(16)
    buffer.rng = np.random.default_rng(seed)
    return stored, buffer.sample(16, env=env)


def _normalized(x: th.Tensor, mean: np.ndarray, var: np.ndarray, eps: float, clip: float) -> th.Tensor:
    return ((x - th.as_tensor(mean, dtype=x.dtype)) / th.as_tensor(np.sqrt(var + eps), dtype=x.dtype)).clamp(-clip, clip)


@pytest.mark.parametrize("algo, policy, env_fn, kwargs", [
    (MADDPG, "MlpPolicy", spread, {}),
    (MADDPG, "LstmPolicy", spread, {"seq_len": 3}),
    (FACMAC, "MlpPolicy", team_spread, {}),
    (MATD3, "MlpPolicy", lambda: ToyEnv(n_agents=2, obs_dims=(2, 3)), {}),  # a state of its own, stored
])
def test_the_buffer_stores_raw_transitions_and_samples_them_normalised(algo, policy, env_fn, kwargs):
    env = MultiAgentVecNormalize(make_vec_env(env_fn, n_copies=2, seed=0), gamma=0.95)
    model = algo(policy, env, seed=0, gamma=0.95, **{**TINY, **kwargs}).learn(136)
    buffer = model.replay_buffer
    last = (buffer.pos - 1) % buffer.buffer_size
    # the newest stored step's next observations are the env's raw ones (68 steps of each copy:
    # no episode of 25 or 10 steps just ended)
    np.testing.assert_array_equal(buffer.next_observations[last].reshape(env.num_envs, -1), env.get_original_obs())
    stored, read = _samples(buffer, env)
    mean, var = env.obs_rms.mean[:, None], env.obs_rms.var[:, None]  # agent-major samples
    for name in ("observations", "next_observations"):
        np.testing.assert_allclose(getattr(read, name), _normalized(getattr(stored, name), mean, var, env.epsilon, 10.0),
                                   rtol=1e-5, atol=1e-6)
    scale = np.sqrt(env.ret_rms.var + env.epsilon)
    np.testing.assert_allclose(read.rewards, (stored.rewards / scale).clamp(-10, 10), rtol=1e-5)
    if buffer.stores_states:
        np.testing.assert_allclose(read.states, _normalized(stored.states, env.state_rms.mean, env.state_rms.var,
                                                            env.epsilon, 10.0), rtol=1e-5, atol=1e-6)
    else:  # the joint observation, of the normalised observations
        np.testing.assert_allclose(read.states, read.observations.transpose(0, 1).reshape(16, -1)[:, buffer._state_index])
    if len(read.actor_inputs) == 2:  # the sequence actors' windows, zero where masked
        window, mask = read.actor_inputs
        raw_window = stored.actor_inputs[0]
        expected = _normalized(raw_window, env.obs_rms.mean[:, None, None], env.obs_rms.var[:, None, None], env.epsilon, 10.0)
        np.testing.assert_allclose(window, expected * mask[None, :, :, None], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(read.next_actor_inputs[0][:, :, -1], read.next_observations)


def test_saved_with_the_model_and_frozen_at_evaluation(tmp_path):
    env = MultiAgentVecNormalize(make_vec_env(spread, n_copies=2, seed=0), gamma=0.95)
    model = MADDPG("MlpPolicy", env, seed=0, **TINY).learn(200)
    statistics = env.obs_rms.mean.copy(), env.obs_rms.count
    # On the training env (frozen during the evaluation) and on a raw env (a frozen copy of the model's statistics)
    on_training_env = evaluate_policy(model, env, n_eval_episodes=2, return_episode_rewards=True)
    assert env.training and env.obs_rms.count == statistics[1]
    np.testing.assert_array_equal(env.obs_rms.mean, statistics[0])
    on_raw_env = evaluate_policy(model, make_vec_env(spread, seed=5), n_eval_episodes=3)
    assert env.obs_rms.count == statistics[1]
    assert on_training_env[1] == [25, 25]

    model.save(tmp_path / "model")
    loaded = MADDPG.load(tmp_path / "model")
    saved = loaded.get_vec_normalize_env()
    assert isinstance(saved, MultiAgentVecNormalize)
    np.testing.assert_array_equal(saved.obs_rms.mean, env.obs_rms.mean)
    np.testing.assert_array_equal(saved.ret_rms.var, env.ret_rms.var)
    assert evaluate_policy(loaded, make_vec_env(spread, seed=5), n_eval_episodes=3) == on_raw_env
    obs = make_vec_env(spread, seed=3).reset()
    np.testing.assert_array_equal(loaded.predict(saved.normalize_obs(obs))[0], model.predict(env.normalize_obs(obs))[0])
    # A raw env given at load is wrapped in the saved statistics; a normalised one keeps its own
    resumed = MADDPG.load(tmp_path / "model", env=make_vec_env(spread, n_copies=2, seed=1))
    assert isinstance(resumed.get_env(), MultiAgentVecNormalize) and resumed.get_vec_normalize_env() is resumed.get_env()
    np.testing.assert_array_equal(resumed.get_env().obs_rms.mean, env.obs_rms.mean)
    own = MultiAgentVecNormalize(make_vec_env(spread, n_copies=2, seed=1))
    assert MADDPG.load(tmp_path / "model", env=own).get_vec_normalize_env() is own
    resumed.learn(100)  # and training goes on


def test_the_eval_callback_evaluates_with_the_training_statistics(tmp_path):
    env = MultiAgentVecNormalize(make_vec_env(spread, seed=0), gamma=0.95)
    eval_env = MultiAgentVecNormalize(make_vec_env(spread, seed=9), training=False, norm_reward=False)
    callback = MultiAgentEvalCallback(eval_env, n_eval_episodes=1, eval_freq=100, log_path=str(tmp_path / "eval"))
    MADDPG("MlpPolicy", env, seed=0, **TINY).learn(200, callback=callback)
    np.testing.assert_array_equal(eval_env.obs_rms.mean, env.obs_rms.mean)  # synced at the last evaluation (200)
    assert len(callback.evaluations_results) == 2 and not eval_env.training


def test_refusals_name_the_problem():
    with pytest.raises(TypeError, match="wraps a MultiAgentVecEnv"):
        MultiAgentVecNormalize(make_vec_env(spread).envs[0])
    three = MultiAgentVecNormalize(make_vec_env(spread, seed=0))
    with pytest.raises(ValueError, match="statistics are of 3 agents"):
        three.frozen(make_vec_env(lambda: spread(n_agents=4), seed=0))
    model = MADDPG("MlpPolicy", make_vec_env(spread, seed=0), seed=0, **TINY).learn(60)
    with pytest.raises(TypeError, match="only a MultiAgentVecNormalize"):
        model.replay_buffer.sample(4, env=model.env)


def test_the_zoo_normalizes_with_the_algorithm_gamma(tmp_path):
    conf = tmp_path / "conf.yml"
    conf.write_text("spread-3a:\n  n_timesteps: 120\n  policy: MlpPolicy\n  learning_starts: 60\n  gamma: 0.9\n"
                    "  normalize: \"dict(norm_obs=True, norm_reward=True)\"\n  policy_kwargs: \"dict(net_arch=[16])\"\n")
    train(["--algo", "maddpg", "--env", "spread-3a", "-f", str(tmp_path), "-conf", str(conf), "--eval-freq", "60",
           "--eval-episodes", "1", "--seed", "0"])
    run = tmp_path / "maddpg" / "spread-3a_1"
    saved = MultiAgentVecNormalize.load(str(run / "spread-3a" / "vecnormalize.pkl"), make_vec_env("spread-3a"))
    assert saved.gamma == 0.9 and saved.obs_rms.count > 120
    loaded = MADDPG.load(run / "spread-3a.zip")
    np.testing.assert_array_equal(loaded.get_vec_normalize_env().obs_rms.mean, saved.obs_rms.mean)
    # rl_zoo3's --trained-agent continues from the saved statistics, not from new ones
    train(["--algo", "maddpg", "--env", "spread-3a", "-f", str(tmp_path), "-conf", str(conf), "--eval-freq", "60",
           "--eval-episodes", "1", "--seed", "1", "-n", "60", "--trained-agent", str(run / "spread-3a.zip")])
    env = make_vec_env("spread-3a")
    continued = MultiAgentVecNormalize.load(str(tmp_path / "maddpg" / "spread-3a_2" / "spread-3a" / "vecnormalize.pkl"), env)
    assert continued.obs_rms.count > saved.obs_rms.count + 50
