import numpy as np
import pytest
import torch as th
from conftest import ALGOS, TINY, discrete_spread, discrete_tag, spread, tag

from sb3_marl.envs import make_vec_env


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("env_fn", [spread, tag, discrete_spread, discrete_tag])
def test_save_load_identical_predictions(tmp_path, algo, env_fn):
    env = make_vec_env(env_fn, n_copies=2, seed=0)
    model = algo("MlpPolicy", env, seed=0, **TINY)
    model.learn(150)
    obs = env.reset()
    expected, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "model")

    for loaded in (algo.load(tmp_path / "model", env=env), algo.load(tmp_path / "model", env=None)):
        actions, _ = loaded.predict(obs, deterministic=True)
        np.testing.assert_array_equal(actions, expected)
        for key, value in model.get_parameters()["policy"].items():
            th.testing.assert_close(loaded.get_parameters()["policy"][key], value, rtol=0, atol=0)
        assert loaded.agent_layout == model.agent_layout
        assert loaded.critic_learning_rate == model.critic_learning_rate
    # Optimizer states travel too: training resumes where it stopped.
    loaded = algo.load(tmp_path / "model", env=env)
    assert loaded.critic.optimizer.state_dict()["state"][0]["step"] == model.critic.optimizer.state_dict()["state"][0]["step"]
    loaded.learn(60, reset_num_timesteps=False)


@pytest.mark.parametrize("algo", ALGOS)
def test_get_set_parameters(algo):
    env = make_vec_env(spread, seed=0)
    source = algo("MlpPolicy", env, seed=0, **TINY).learn(100)
    target = algo("MlpPolicy", env, seed=1, **TINY)
    obs = env.reset()
    assert not np.array_equal(source.predict(obs)[0], target.predict(obs)[0])
    target.set_parameters(source.get_parameters())
    np.testing.assert_array_equal(source.predict(obs)[0], target.predict(obs)[0])


def test_replay_buffer_round_trip(tmp_path):
    algo = ALGOS[0]
    env = make_vec_env(tag, n_copies=2, seed=0)
    model = algo("MlpPolicy", env, seed=0, **TINY).learn(120)
    model.save_replay_buffer(tmp_path / "buffer")
    other = algo("MlpPolicy", env, seed=0, **TINY)
    other.load_replay_buffer(tmp_path / "buffer")
    assert other.replay_buffer.size() == model.replay_buffer.size() == 60
    for name in model.replay_buffer.array_names:
        np.testing.assert_array_equal(getattr(other.replay_buffer, name), getattr(model.replay_buffer, name))
    other.learn(60)  # and it trains from it


def test_saved_replay_buffer_holds_its_filled_rows_only(tmp_path, monkeypatch):
    """2k steps in a 500k buffer: a file of the stored steps, not of the capacity (264 MB before); old files load."""
    from sb3_marl import MADDPG
    from sb3_marl.common.buffers import MultiAgentReplayBuffer, _to_numpy

    settings = {"buffer_size": 500_000, "learning_starts": 10_000, "seed": 0}
    model = MADDPG("MlpPolicy", "spread-3a", **settings).learn(2000)  # no update: filling only
    model.save_replay_buffer(tmp_path / "buffer")
    assert (tmp_path / "buffer.pkl").stat().st_size < 5e6
    other = MADDPG("MlpPolicy", "spread-3a", **settings)
    other.load_replay_buffer(tmp_path / "buffer")
    for loaded in (other.replay_buffer,):
        assert (loaded.pos, loaded.full, loaded.buffer_size) == (2000, False, 500_000)
        for name in model.replay_buffer.array_names:
            np.testing.assert_array_equal(getattr(loaded, name), getattr(model.replay_buffer, name))
    # a file written with every row, as before
    monkeypatch.setattr(
        MultiAgentReplayBuffer,
        "__getstate__",
        lambda self: {**self.__dict__, **{name: _to_numpy(getattr(self, name)) for name in self.array_names}},
    )
    model.save_replay_buffer(tmp_path / "full")
    monkeypatch.undo()
    assert (tmp_path / "full.pkl").stat().st_size > 100e6
    other.load_replay_buffer(tmp_path / "full")
    for name in model.replay_buffer.array_names:
        np.testing.assert_array_equal(getattr(other.replay_buffer, name), getattr(model.replay_buffer, name))
    other.learn(200, reset_num_timesteps=False)


def test_a_buffer_larger_than_the_memory_warns(monkeypatch):
    """As SB3's ReplayBuffer: the arrays' bytes at full capacity against the memory available."""
    import collections

    from sb3_marl.common import buffers

    memory = collections.namedtuple("memory", "available")
    monkeypatch.setattr(buffers.psutil, "virtual_memory", lambda: memory(10**8))
    env = make_vec_env(spread)
    with pytest.warns(UserWarning, match=r"buffer 0\.53GB > 0\.10GB \(1000000 joint transitions of 528 bytes\)"):
        buffers.MultiAgentReplayBuffer(1_000_000, env.observation_space, env.action_space, layout=env.layout)
