"""n-step returns: the replay buffer's sums against a hand computation, episode ends, truncation, the write boundary."""

import numpy as np
import pytest
import torch as th
from conftest import TINY, spread, team_spread
from toy_envs import ToyEnv

from sb3_marl import FACMAC, MADDPG, MATD3
from sb3_marl.common.buffers import MultiAgentReplayBuffer, SequenceReplayBuffer
from sb3_marl.envs import make_vec_env

GAMMA = 0.9


def filled(buffer_class, n_steps: int, steps: int = 12, **kwargs):
    """
    A buffer of one copy of two agents, filled by hand: at step t agent a gets reward 10 t + a, observes
    ``[t, a]`` and then ``[t + 1, a]``; step 4 terminates an episode, step 8 is truncated.
    """
    env = make_vec_env(lambda: ToyEnv(n_agents=2), seed=0)
    buffer = buffer_class(100, env.observation_space, env.action_space, layout=env.layout, n_steps=n_steps, gamma=GAMMA,
                          **kwargs)
    for t in range(steps):
        obs = np.array([[t, a] for a in range(2)], dtype=np.float32)
        done = np.full(2, t in (4, 8))
        infos = [{"TimeLimit.truncated": t == 8} for _ in range(2)]
        buffer.add(obs, obs + [1, 0], np.zeros((1, 2, 1)), np.array([10.0 * t, 10.0 * t + 1]), done, infos,
                   state=np.zeros((1, env.layout.state_dim)), next_state=np.zeros((1, env.layout.state_dim)))
    return buffer


def hand(t: int, n: int, last_stored: int = 11) -> tuple[np.ndarray, int, float, float]:
    """Agent 0 and 1's n-step return from t, the step whose next observation is bootstrapped, its discount, done."""
    returns, k = np.zeros(2), t
    for i in range(n):
        k = t + i
        returns += GAMMA**i * np.array([10.0 * k, 10.0 * k + 1])
        if k in (4, 8) or k == last_stored:
            break
    return returns, k, GAMMA ** (k - t + 1), float(k == 4)  # step 8 is truncated: bootstrapped


@pytest.mark.parametrize("t", [0, 1, 2, 3, 4, 5, 6, 9, 10, 11])
def test_n_step_samples_match_a_hand_computation(t):
    buffer = filled(MultiAgentReplayBuffer, n_steps=3)
    samples = buffer._get_samples(np.array([t]))
    returns, last, discount, done = hand(t, 3)
    np.testing.assert_allclose(samples.rewards[:, 0], returns, rtol=1e-6)
    np.testing.assert_array_equal(samples.observations[:, 0, 0], [t, t])  # the transition starts at t
    np.testing.assert_array_equal(samples.next_observations[:, 0, 0], [last + 1, last + 1])
    assert float(samples.discounts[0]) == pytest.approx(discount)
    np.testing.assert_array_equal(samples.dones[:, 0], [done, done])


def test_one_step_is_the_plain_buffer():
    one, plain = filled(MultiAgentReplayBuffer, n_steps=1), filled(MultiAgentReplayBuffer, n_steps=1)
    for buffer in (one, plain):
        buffer.rng = np.random.default_rng(0)
    a, b = one.sample(8), plain.sample(8)
    assert a.discounts is None
    for x, y in zip(a, b, strict=True):
        if isinstance(x, th.Tensor):
            assert th.equal(x, y)


def test_sequence_windows_follow_the_last_step():
    buffer = filled(SequenceReplayBuffer, n_steps=3, seq_len=2)
    samples = buffer._get_samples(np.array([1]))  # steps 1, 2, 3: the next window ends at step 3's next observation
    window, mask = samples.next_actor_inputs
    np.testing.assert_array_equal(window[0, 0, :, 0], [3, 4])
    assert mask[0].all()
    window, _ = samples.actor_inputs  # the actors' own window still ends at step 1
    np.testing.assert_array_equal(window[0, 0, :, 0], [0, 1])


def test_a_full_buffer_does_not_sum_across_its_write_position():
    env = make_vec_env(lambda: ToyEnv(n_agents=2), seed=0)
    buffer = MultiAgentReplayBuffer(5, env.observation_space, env.action_space, layout=env.layout, n_steps=4, gamma=GAMMA)
    for t in range(7):  # positions 0, 1 hold steps 5, 6; position 1 is the newest
        obs = np.full((2, 2), t, dtype=np.float32)
        buffer.add(obs, obs + 1, np.zeros((1, 2, 1)), np.full(2, float(t)), np.zeros(2, dtype=bool), [{}, {}],
                   state=np.zeros((1, env.layout.state_dim)), next_state=np.zeros((1, env.layout.state_dim)))
    samples = buffer._get_samples(np.array([0, 3]))  # step 5 (then 6, the newest) and step 3 (4, 5, 6)
    np.testing.assert_allclose(samples.rewards[0], [5 + GAMMA * 6, 3 + GAMMA * 4 + GAMMA**2 * 5 + GAMMA**3 * 6])
    np.testing.assert_allclose(samples.discounts, [GAMMA**2, GAMMA**4], rtol=1e-6)
    np.testing.assert_array_equal(samples.next_observations[0, :, 0], [7, 7])


@pytest.mark.parametrize("algo, env_fn", [(MADDPG, spread), (MATD3, spread), (FACMAC, team_spread)])
def test_algorithms_learn_from_n_step_returns(tmp_path, algo, env_fn):
    model = algo("MlpPolicy", make_vec_env(env_fn, n_copies=2, seed=0), n_steps=5, gamma=0.9, seed=0, **TINY)
    assert (model.replay_buffer.n_steps, model.replay_buffer.gamma) == (5, 0.9)
    model.learn(200)
    assert model.replay_buffer.sample(4).discounts.shape == (4,)
    model.save(tmp_path / "model")
    loaded = algo.load(tmp_path / "model", env=make_vec_env(env_fn, n_copies=2, seed=1))
    assert loaded.n_steps == 5 and loaded.replay_buffer.n_steps == 5
    obs = make_vec_env(env_fn, seed=3).reset()
    np.testing.assert_array_equal(loaded.predict(obs)[0], model.predict(obs)[0])


def test_bad_n_steps_is_a_clear_error():
    with pytest.raises(ValueError, match="n_steps is the length of the n-step returns"):
        MADDPG("MlpPolicy", make_vec_env(spread, seed=0), n_steps=0)
    with pytest.raises(ValueError, match="n_steps is the length of the n-step returns"):
        filled(MultiAgentReplayBuffer, n_steps=1.5)


def test_a_loaded_buffer_takes_the_models_n_steps(tmp_path, monkeypatch):
    """A buffer file holds one-step transitions: the loading model's n_steps and gamma sum them, also for a file
    written before n-step returns (no n_steps nor gamma in it)."""
    env = make_vec_env(spread, seed=0)
    model = MADDPG("MlpPolicy", env, seed=0, **TINY).learn(60)
    pickled = MultiAgentReplayBuffer.__getstate__
    monkeypatch.setattr(
        MultiAgentReplayBuffer,
        "__getstate__",
        lambda self: {key: value for key, value in pickled(self).items() if key not in ("n_steps", "gamma")},
    )
    model.save_replay_buffer(tmp_path / "buffer")
    monkeypatch.undo()
    other = MADDPG("MlpPolicy", env, seed=0, n_steps=3, gamma=GAMMA, **TINY)
    other.load_replay_buffer(tmp_path / "buffer")
    assert (other.replay_buffer.n_steps, other.replay_buffer.gamma) == (3, GAMMA)
    discounts = other.replay_buffer.sample(32).discounts
    assert th.isin(discounts, th.tensor([GAMMA, GAMMA**2, GAMMA**3])).all() and (discounts < GAMMA - 1e-6).any()
