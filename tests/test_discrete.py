"""Discrete and MultiDiscrete actions: the Gumbel-softmax actors, one-hot critics, choices in the buffer."""

import numpy as np
import pytest
import torch as th
from conftest import POLICIES, TINY, discrete_spread, for_policy
from gymnasium import spaces
from toy_envs import ToyEnv

from sb3_marl import FACMAC, MADDPG, MATD3, evaluate_policy
from sb3_marl.common.agent_layout import AgentLayout
from sb3_marl.common.distributions import CategoricalActions
from sb3_marl.envs import make_vec_env

SEQUENCE_TINY = {**TINY, "seq_len": 3, "policy_kwargs": {"net_arch": [16], "hidden_size": 16, "ff_dim": 16}}


def mixed_sizes_env(**kwargs):
    # MultiDiscrete of two sub-actions, one of one, and a Discrete with a start: every padding at once.
    return ToyEnv(act_nvec=[(3, 4), (2,), spaces.Discrete(3, start=-1)], max_steps=8, **kwargs)


def _layout(env) -> AgentLayout:
    env.reset(seed=0)
    return AgentLayout.from_env(env)


def test_layout_of_discrete_actions():
    lay = _layout(mixed_sizes_env())
    assert lay.discrete and lay.act_nvec == ((3, 4), (2,), (3,)) and lay.act_scalar == (False, False, True)
    assert lay.max_act_dim == 2 and lay.n_choices == 4 and lay.act_width == 8
    expected_mask = [[1, 1, 1, 0, 1, 1, 1, 1], [1, 1, 0, 0, 0, 0, 0, 0], [1, 1, 1, 0, 0, 0, 0, 0]]
    np.testing.assert_array_equal(lay.width_mask(), expected_mask)
    assert lay.act_low[2] == (-1.0,) and lay.act_high[2] == (1.0,)
    assert "discrete actions [[3, 4], [2], [3]]" in lay.describe()
    # The VecEnv's space holds every agent's action: per sub-action, from the smallest start to the largest action
    space = lay.vec_action_space()
    assert isinstance(space, spaces.MultiDiscrete) and list(space.start) == [-1, 0] and list(space.nvec) == [4, 4]


def test_straight_through_backward_equals_relaxed_softmax():
    lay = _layout(mixed_sizes_env())
    head = CategoricalActions(lay)
    th.manual_seed(0)
    logits = head(th.randn(lay.n_agents, 6, lay.act_width)).detach().requires_grad_(True)
    gumbel = -th.log(-th.log(th.rand(logits.shape)))
    weights = th.randn(logits.shape)
    for temperature in (1.0, 0.5):
        hard = head.straight_through(logits, temperature, gumbel)
        # Forward: one-hot, one 1 per real sub-action, nothing on padding.
        assert set(hard.detach().unique().tolist()) <= {0.0, 1.0}
        per_block = hard.detach().view(lay.n_agents, 6, lay.max_act_dim, lay.n_choices).sum(-1)
        np.testing.assert_array_equal(per_block.numpy(), np.broadcast_to(lay.entry_mask()[:, None], per_block.shape))
        (grad_st,) = th.autograd.grad((hard * weights).sum(), logits)
        # Backward: the relaxed sample's gradient.
        blocks = (logits + gumbel).view(lay.n_agents, 6, lay.max_act_dim, lay.n_choices) / temperature
        relaxed = th.softmax(blocks, dim=-1).flatten(-2) * head.width_mask
        (grad_soft,) = th.autograd.grad((relaxed * weights).sum(), logits)
        th.testing.assert_close(grad_st, grad_soft, rtol=0, atol=0)
        assert grad_st.abs().sum() > 0


def test_greedy_and_smoothed_targets():
    lay = _layout(mixed_sizes_env())
    head = CategoricalActions(lay)
    logits = head(th.randn(lay.n_agents, 500, lay.act_width))
    greedy = head.greedy(logits)
    expected = head.one_hot(logits.view(lay.n_agents, 500, 2, 4).argmax(-1) * head.sub_mask.long())
    th.testing.assert_close(greedy, expected)
    smoothed = head.greedy(logits, noise_scale=1.0, noise_clip=0.5)
    assert (smoothed * (1 - head.width_mask)).abs().sum() == 0  # never a padded choice
    assert 0 < (smoothed != greedy).any(-1).float().mean() < 1  # the clipped noise changes some choices only
    # a clip of 0 means no noise, as for Box actions (it meant "no clip" before)
    th.testing.assert_close(head.greedy(logits, noise_scale=1.0, noise_clip=0.0), greedy)
    unclipped = head.greedy(logits, noise_scale=1.0)
    assert (unclipped != greedy).any(-1).float().mean() > (smoothed != greedy).any(-1).float().mean()


def test_env_gets_actions_in_its_spaces():
    env = mixed_sizes_env()
    model = MADDPG("MlpPolicy", env, seed=0, **TINY)
    model.learn(120)  # ToyEnv asserts that every action is in its agent's space
    received = env.received_actions
    assert isinstance(received[-1]["agent_2"].item(), int) and received[-1]["agent_0"].shape == (2,)
    assert {int(a["agent_2"]) for a in received} == {-1, 0, 1}  # the start is applied
    # The buffer holds 0-based choices in the smallest type and gives the critics one-hot blocks.
    buf = model.replay_buffer
    assert buf.actions.dtype == np.uint8
    stored = buf.actions[: buf.pos, 0]
    np.testing.assert_array_equal(stored[:, 1, 1], 0)  # agent_1's padded sub-action
    np.testing.assert_array_equal(stored[-1, 2, 0], received[-1]["agent_2"] + 1)
    np.testing.assert_array_equal(stored[-1, 0], received[-1]["agent_0"])
    sample = buf._gather(np.array([buf.pos - 1]), np.array([0]))
    one_hot = sample.actions[:, 0].view(3, 2, 4)
    for a, choices in enumerate(stored[-1]):
        for j, n_sub in enumerate(model.agent_layout.act_nvec[a]):
            assert one_hot[a, j].argmax() == choices[j] and one_hot[a, j].sum() == 1 and n_sub > choices[j]
    assert one_hot[1, 1].sum() == 0


def test_predict_shapes_and_sampling():
    env = make_vec_env(mixed_sizes_env, n_copies=2, seed=0)
    model = MADDPG("MlpPolicy", env, seed=0, **TINY)
    obs = env.reset()
    actions, _ = model.predict(obs, deterministic=True)
    assert actions.shape == (6, 2) and actions.dtype == np.int64  # MultiDiscrete agents: (slots, sub-actions)
    single, _ = model.predict({f"agent_{i}": obs[i, : model.agent_layout.obs_dims[i]] for i in range(3)})
    assert set(single) == {"agent_0", "agent_1", "agent_2"} and isinstance(single["agent_2"], int)
    # predict(deterministic=False) samples each categorical: its frequencies follow the softmax of the logits.
    th.manual_seed(0)
    logits, _ = model.policy.actor_outputs(obs[:3])
    probs = th.softmax(th.as_tensor(logits[0, 0, :3]), -1).numpy()
    draws = np.array([model.predict(obs, deterministic=False)[0][0, 0] for _ in range(3000)])
    np.testing.assert_allclose(np.bincount(draws, minlength=3) / 3000, probs, atol=0.03)


def test_exploration_samples_the_categorical():
    env = make_vec_env(lambda: ToyEnv(act_nvec=[4, 4]), seed=0)
    model = MADDPG("MlpPolicy", env, seed=0, epsilon=0.0, **{**TINY, "learning_starts": 0})
    model._last_obs = env.reset()
    logits, _ = model.policy.actor_outputs(model._last_obs)
    probs = th.softmax(th.as_tensor(logits[0]), -1).numpy()
    draws = np.stack([model._sample_action(0, None, env.num_envs)[1][0, :, 0] for _ in range(4000)])
    for agent in range(2):
        np.testing.assert_allclose(np.bincount(draws[:, agent], minlength=4) / 4000, probs[agent], atol=0.03)
    # epsilon 1: uniform choices, whatever the policy
    model.epsilon = 1.0
    draws = np.stack([model._sample_action(0, None, env.num_envs)[1][0, 0, 0] for _ in range(4000)])
    np.testing.assert_allclose(np.bincount(draws, minlength=4) / 4000, 0.25, atol=0.03)


@pytest.mark.slow
@pytest.mark.parametrize("policy", POLICIES)
@pytest.mark.parametrize(
    "algo_kwargs", [{}, {"utilities": "simulated"}, {"mixer_start": 100}], ids=["direct", "simulated", "staged"]
)
def test_facmac_discrete(policy, algo_kwargs, tmp_path):
    env = make_vec_env(lambda: discrete_spread(n_agents=2, local_ratio=0.0), seed=0)
    tiny = TINY if policy == "MlpPolicy" else for_policy(policy, SEQUENCE_TINY)
    model = FACMAC(policy, env, seed=0, **tiny, **algo_kwargs)
    model.learn(150)
    obs = env.reset()
    expected, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "model")
    np.testing.assert_array_equal(FACMAC.load(tmp_path / "model").predict(obs, deterministic=True)[0], expected)


@pytest.mark.parametrize("policy", POLICIES)
def test_sequence_and_matd3_with_multidiscrete(policy, tmp_path):
    env = make_vec_env(mixed_sizes_env, n_copies=2, seed=0)
    tiny = TINY if policy == "MlpPolicy" else for_policy(policy, SEQUENCE_TINY)
    model = MATD3(policy, env, seed=0, **tiny)
    model.learn(150)
    obs = env.reset()
    expected, _state = model.predict(obs, deterministic=True)
    model.save(tmp_path / "model")
    loaded = MATD3.load(tmp_path / "model", env=env)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], expected)
    loaded.learn(60, reset_num_timesteps=False)


@pytest.mark.slow
def test_discrete_maddpg_beats_random_on_spread():
    """
    Measured (2-agent discrete spread, 25-step episodes, 5,000 env steps, 20 evaluation episodes on the same seeds):
    seeds 0-3 score -22.8, -22.8, -19.8, -22.2 against uniformly random actions -46.2 (a margin of 23-26); the margin
    asserted is 10. The untrained greedy policies of seeds 0-1 score -82.6 and -70.3, so the check fails without
    learning.
    """

    def env_fn():
        return discrete_spread(n_agents=2, max_cycles=25)

    eval_env = make_vec_env(env_fn)

    class RandomPolicy:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.random.randint(0, 5, len(obs)), state

    np.random.seed(0)
    eval_env.seed(123)
    random_return, _ = evaluate_policy(RandomPolicy(), eval_env, n_eval_episodes=20)
    kwargs = {"learning_starts": 1000, "batch_size": 128, "policy_kwargs": {"net_arch": [64, 64]}}
    model = MADDPG("MlpPolicy", make_vec_env(env_fn, seed=0), seed=0, **kwargs)
    model.learn(5000)
    eval_env.seed(123)
    learned_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=20)
    assert learned_return > random_return + 10, f"{learned_return:.1f} vs random {random_return:.1f}"
