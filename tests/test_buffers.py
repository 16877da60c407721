import numpy as np
import pytest
import supersuit as ss
import torch as th
from conftest import TINY, discrete_spread, spread, tag
from toy_envs import ToyEnv

from sb3_marl import MADDPG
from sb3_marl.common.buffers import MultiAgentReplayBuffer, SequenceReplayBuffer
from sb3_marl.common.vec_env import MultiAgentVecEnv
from sb3_marl.envs import make_env, make_vec_env


class RecordingVecEnv(MultiAgentVecEnv):
    """The multi-agent VecEnv, recording what it returned: the observations and state of each step, and so on."""

    def reset(self):
        obs = super().reset()
        self.obs, self.states, self.steps = [obs], [self.get_state()], []
        return obs

    def step_async(self, actions):
        self.sent_actions = np.array(actions, copy=True)
        super().step_async(actions)

    def step_wait(self):
        obs, rewards, dones, infos = super().step_wait()
        self.obs.append(obs)
        self.states.append(self.get_state())
        self.steps.append({"actions": self.sent_actions, "rewards": rewards, "dones": dones, "infos": infos})
        return obs, rewards, dones, infos


def test_slots_follow_supersuit_order():
    ours = make_vec_env(tag, n_copies=2, seed=7)
    theirs = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(ss.pad_observations_v0(tag())), 2, base_class="stable_baselines3"
    )
    # (SuperSuit's own `reset(seed=...)` crashes: ConcatVecEnv has no `seed`; its inner reset takes one.)
    np.testing.assert_array_equal(ours.reset(), theirs.venv.reset(seed=7)[0])
    actions = np.random.default_rng(0).uniform(0, 1, (8, 5)).astype(np.float32)
    obs, rewards, dones, _ = ours.step(actions)
    obs2, rewards2, dones2, _ = theirs.step(actions)
    np.testing.assert_allclose(obs, obs2, rtol=1e-6)
    np.testing.assert_allclose(rewards, rewards2, rtol=1e-6)
    np.testing.assert_array_equal(dones, dones2)


@pytest.mark.parametrize("terminate_at,truncated", [(None, True), (3, False)])
def test_truncation_is_not_termination(terminate_at, truncated):
    env = make_vec_env(lambda: ToyEnv(max_steps=5, terminate_at=terminate_at), n_copies=2, seed=0)
    model = MADDPG("MlpPolicy", env, learning_starts=1000, **{k: v for k, v in TINY.items() if k != "learning_starts"})
    model.learn(20)
    buf = model.replay_buffer
    length = 5 if terminate_at is None else 3
    end = length - 1  # index of the last step of the first episode
    # Global state: ToyEnv's state() ends with the step counter.
    np.testing.assert_array_equal(buf.states[:length, 0, -1], np.arange(length))
    # The next state of the last step is the terminal state, not the reset one...
    assert buf.next_states[end, 0, -1] == length and buf.states[end + 1, 0, -1] == 0
    # ... and likewise the next observation (obs = [position, step]).
    np.testing.assert_array_equal(buf.next_observations[end, :, :, 1], length)
    np.testing.assert_array_equal(buf.observations[end + 1, :, :, 1], 0)
    assert buf.dones[end].all() and not buf.dones[:end].any()
    assert buf.timeouts[end].all() == truncated
    # What the TD target sees: a time-limit cut-off is bootstrapped, a termination is not.
    sample = buf._get_samples(np.full(4, end))
    np.testing.assert_array_equal(sample.dones.numpy(), 0.0 if truncated else 1.0)
    assert sample.dones.shape == (2, 4) and sample.observations.shape == (2, 4, 2) and sample.states.shape == (4, 3)


def test_state_defaults_to_joint_observation():
    class NoState(ToyEnv):
        def state(self):
            raise NotImplementedError

    env = make_vec_env(NoState, seed=0)
    assert not env.layout.has_state and env.layout.state_dim == 4
    obs = env.reset()
    np.testing.assert_array_equal(env.get_state()[0], obs[:, :2].ravel())


def test_padding_of_heterogeneous_agents():
    env = make_vec_env(tag, seed=0)
    assert env.layout.obs_dims == (16, 16, 16, 14) and env.observation_space.shape == (16,)
    model = MADDPG("MlpPolicy", env, **TINY).learn(60)
    # The good agent's observation has 14 entries: the padded two are zero in the buffer.
    np.testing.assert_array_equal(model.replay_buffer.observations[:60, 0, 3, 14:], 0.0)


def test_buffer_wraps():
    env = make_vec_env(spread, n_copies=2, seed=0)
    model = MADDPG("MlpPolicy", env, buffer_size=40, **TINY).learn(100)
    buf = model.replay_buffer
    assert buf.buffer_size == 20 and buf.full and buf.size() == 20
    assert buf.sample(8).observations.shape == (3, 8, 18)


def test_buffer_stores_what_the_env_returned():
    env = RecordingVecEnv([tag, tag])
    env.seed(0)
    # 50 steps of each copy: random actions, then (past learning_starts) the policy's; tag's episodes end at step 25.
    model = MADDPG("MlpPolicy", env, seed=0, **TINY).learn(100)
    buf, n, n_agents = model.replay_buffer, 50, env.n_agents
    assert buf.pos == len(env.steps) == n

    def per_copy(key):  # (n, n_copies, n_agents, ...) from the per-slot arrays of every step
        values = np.stack([step[key] for step in env.steps])
        return values.reshape(n, 2, n_agents, *values.shape[2:])

    np.testing.assert_array_equal(buf.rewards[:n], per_copy("rewards"))
    dones = per_copy("dones")
    np.testing.assert_array_equal(buf.dones[:n], dones)
    assert dones[[24, 49]].all() and dones.sum() == 2 * 2 * n_agents
    # What the env was sent is the stored scaled action in the agents' units.
    np.testing.assert_allclose(model.policy.unscale_action(buf.actions[:n]), per_copy("actions"), rtol=1e-6, atol=1e-7)
    obs = np.stack(env.obs).reshape(n + 1, 2, n_agents, -1)
    np.testing.assert_array_equal(buf.observations[:n], obs[:n])
    # The next observation is the following step's, except at an episode's end: the terminal one, not the reset one.
    next_obs, next_states = obs[1:].copy(), np.stack(env.states[1:])
    for t, copy in zip(*np.nonzero(dones[:, :, 0]), strict=True):
        infos = env.steps[t]["infos"][copy * n_agents : (copy + 1) * n_agents]
        next_obs[t, copy] = [info["terminal_observation"] for info in infos]
        next_states[t, copy] = infos[0]["terminal_state"]
        assert not np.array_equal(next_obs[t, copy], obs[t + 1, copy])
    np.testing.assert_array_equal(buf.next_observations[:n], next_obs)
    # mpe2's state() is the joint observation: not stored, rebuilt from the observations when sampled
    assert not buf.stores_states and not hasattr(buf, "states")
    sample = buf._gather(np.arange(n).repeat(2), np.tile([0, 1], n))
    state_dim = env.layout.state_dim
    np.testing.assert_array_equal(sample.states.numpy(), np.stack(env.states[:n]).reshape(2 * n, state_dim))
    np.testing.assert_array_equal(sample.next_states.numpy(), next_states.reshape(2 * n, state_dim))


@pytest.mark.parametrize("make", [tag, lambda: make_env("predator-prey")], ids=["mpe2", "scenario"])
def test_state_is_the_joint_observation_when_the_env_says_so_or_mpe2_builds_it(make):
    env = make_vec_env(make, seed=0)
    assert not env.layout.has_state
    for _ in range(30):  # through an episode end
        env.step(np.random.default_rng(0).uniform(0, 1, (env.num_envs, env.action_space.shape[0])).astype(np.float32))
        np.testing.assert_array_equal(env.get_state()[0], np.asarray(env.envs[0].state(), dtype=np.float32).ravel())
    # a state that is not the joint observation is stored (ToyEnv's: positions and the step count)
    toy = make_vec_env(ToyEnv, seed=0)
    assert toy.layout.has_state
    model = MADDPG("MlpPolicy", toy, **TINY)
    assert model.replay_buffer.stores_states and model.replay_buffer.states.shape[-1] == 3


def test_bytes_per_transition_without_the_duplicated_state():
    model = MADDPG("MlpPolicy", make_vec_env(tag, seed=0), buffer_size=1000, **TINY)
    lay = model.agent_layout
    per_step = model.replay_buffer.nbytes / model.replay_buffer.buffer_size
    # observations and next observations, actions, rewards, dones, timeouts; no states
    assert per_step == 4 * lay.n_agents * (2 * lay.max_obs_dim + lay.max_act_dim + 3)


def _fill(buffer, env, rng, n_steps):
    for _ in range(n_steps):
        obs = rng.standard_normal((env.num_envs, env.observation_space.shape[0])).astype(np.float32)
        if env.layout.discrete:
            actions = rng.integers(0, env.layout.n_choices, (buffer.n_copies, env.layout.n_agents, env.layout.max_act_dim))
        else:
            actions = rng.uniform(-1, 1, (buffer.n_copies, env.layout.n_agents, env.layout.max_act_dim))
        dones = rng.random(env.num_envs) < 0.1
        infos = [{"TimeLimit.truncated": bool(d and rng.random() < 0.5)} for d in dones]
        states = rng.standard_normal((buffer.n_copies, env.layout.state_dim)).astype(np.float32)
        buffer.add(obs, obs + 1, actions, rng.standard_normal(env.num_envs), dones, infos, state=states, next_state=states)


@pytest.mark.parametrize("n_steps", [1, 3])
@pytest.mark.parametrize("sequence", [False, True])
@pytest.mark.parametrize("env_fn", [spread, discrete_spread, tag])
def test_device_storage_samples_as_numpy_storage(tmp_path, sequence, env_fn, n_steps):
    """Tensors on the device (here the CPU) and numpy arrays: the same samples, through wrap-around, a re-layout of
    the copies and a checkpoint of the filled rows; with one-step and with n-step returns."""
    env = make_vec_env(env_fn, n_copies=2)
    kind = SequenceReplayBuffer if sequence else MultiAgentReplayBuffer
    extra = {"seq_len": 4} if sequence else {}
    extra |= {"n_steps": n_steps, "gamma": 0.9} if n_steps > 1 else {}
    buffers = [
        kind(60, env.observation_space, env.action_space, layout=env.layout, n_copies=2, device_storage=on_device, **extra)
        for on_device in (False, True)
    ]
    assert isinstance(buffers[1].observations, th.Tensor) and isinstance(buffers[0].observations, np.ndarray)
    assert buffers[0].nbytes == buffers[1].nbytes

    def same_samples():
        for buffer in buffers:
            buffer.rng = np.random.default_rng(0)
        a, b = (buffer.sample(16) for buffer in buffers)
        for x, y in zip(a, b, strict=True):
            if x is None:  # no n-step returns: no discounts
                assert y is None
                continue
            for u, v in zip(x if isinstance(x, tuple) else (x,), y if isinstance(y, tuple) else (y,), strict=True):
                assert th.equal(u, v)

    for buffer in buffers:
        _fill(buffer, env, np.random.default_rng(1), 45)  # past the 30 steps per copy: wrapped
    same_samples()
    for buffer in buffers:
        buffer.set_n_copies(3)
    assert isinstance(buffers[1].observations, th.Tensor)
    same_samples()
    restored = kind(60, env.observation_space, env.action_space, layout=env.layout, n_copies=3, device_storage=True, **extra)
    restored.restore_filled_snapshot(buffers[0].filled_snapshot())
    buffers[1] = restored
    same_samples()


@pytest.mark.parametrize("policy", ["MlpPolicy", "LstmPolicy"])
def test_device_storage_trains_as_numpy_storage(tmp_path, policy):
    extra = {"seq_len": 3} if policy == "LstmPolicy" else {}
    models = [
        MADDPG(policy, make_vec_env(spread, seed=0), seed=0, replay_buffer_kwargs={"device_storage": on_device}, **extra,
               **TINY).learn(120)
        for on_device in (False, True)
    ]
    assert isinstance(models[1].replay_buffer.observations, th.Tensor)
    for a, b in zip(models[0].policy.parameters(), models[1].policy.parameters(), strict=True):
        assert th.equal(a, b)
    # Saved as numpy, put back on the device when loaded.
    models[1].save_replay_buffer(tmp_path / "buffer")
    models[0].load_replay_buffer(tmp_path / "buffer")
    assert isinstance(models[0].replay_buffer.observations, th.Tensor)
    assert th.equal(models[0].replay_buffer.observations, models[1].replay_buffer.observations)
