"""Agents with different action (and observation) sizes: the padding of actions, end to end."""

import numpy as np
import pytest
import torch as th
from conftest import ALGOS, TINY
from toy_envs import ToyEnv

from sb3_marl import FACMAC
from sb3_marl.envs import make_vec_env

ACT_DIMS, OBS_DIMS = (1, 3), (2, 4)
# Agent 1's bounds are not [-1, 1]: the unscaling to each agent's own bounds shows.
ACT_BOUNDS = ((-1.0, 1.0), (0.0, 2.0))
N_COPIES, STEPS = 2, 300


def uneven_env(team_reward: bool = False):
    return make_vec_env(
        lambda: ToyEnv(act_dims=ACT_DIMS, act_bounds=ACT_BOUNDS, obs_dims=OBS_DIMS, team_reward=team_reward),
        n_copies=N_COPIES,
        seed=0,
    )


@pytest.fixture(scope="module", params=[*ALGOS, FACMAC], ids=lambda algo: algo.__name__)
def trained(request):
    """A model trained on the uneven env (FACMAC with the team reward), its parameters before training and the env."""
    algo = request.param
    th.set_num_threads(1)
    env = uneven_env(team_reward=algo is FACMAC)
    model = algo("MlpPolicy", env, seed=0, **TINY)
    before = {name: p.detach().clone() for name, p in model.policy.named_parameters()}
    model.learn(STEPS)
    return model, before, env


def test_layout_reads_the_true_sizes(trained):
    _, _, env = trained
    assert env.layout.act_dims == ACT_DIMS and env.layout.obs_dims == OBS_DIMS
    assert env.action_space.shape == (3,) and env.observation_space.shape == (4,)


def test_padded_entries_stored_as_zero(trained):
    model, _, _ = trained
    buf = model.replay_buffer
    n = buf.pos
    assert n == STEPS // N_COPIES and not buf.full
    # Agent 0 has one action and two observation entries: the rest is padding, exactly 0, before and after
    # learning_starts (random actions, then the policy's with noise and epsilon-random actions).
    assert (buf.actions[:n, :, 0, 1:] == 0).all()
    assert (buf.observations[:n, :, 0, 2:] == 0).all() and (buf.next_observations[:n, :, 0, 2:] == 0).all()
    # The real entries are not: agent 1's three actions all vary.
    assert (buf.actions[:n, :, 1].std(axis=(0, 1)) > 0.1).all()
    assert np.abs(buf.actions[:n]).max() <= 1.0  # the buffer holds scaled actions


def test_env_receives_each_agents_true_size_in_its_bounds(trained):
    model, _, env = trained
    buf = model.replay_buffer
    for copy, par_env in enumerate(env.envs):
        assert len(par_env.received_actions) == STEPS // N_COPIES
        for t, actions in enumerate(par_env.received_actions):
            for a, agent in enumerate(env.agents):
                action, (low, high) = actions[agent], ACT_BOUNDS[a]
                assert action.shape == (ACT_DIMS[a],) and par_env.action_space(agent).contains(action)
                assert (low <= action).all() and (action <= high).all()
                # What the env got is the stored scaled action, unscaled to the agent's own bounds.
                stored = buf.actions[t, copy, a, : ACT_DIMS[a]]
                np.testing.assert_allclose(action, low + 0.5 * (stored + 1.0) * (high - low), rtol=1e-6, atol=1e-6)
    # The agent with bounds [0, 2] got actions on both sides of 1 (the middle): the unscaling is its own.
    agent_1 = np.concatenate([acts["agent_1"] for par_env in env.envs for acts in par_env.received_actions])
    assert agent_1.min() < 0.5 and agent_1.max() > 1.5


def test_predict_dict_returns_true_sizes(trained):
    model, _, env = trained
    par_env = ToyEnv(act_dims=ACT_DIMS, act_bounds=ACT_BOUNDS, obs_dims=OBS_DIMS)
    obs, _ = par_env.reset(seed=3)
    actions, state = model.predict(obs, deterministic=True)
    assert state is None and set(actions) == set(env.agents)
    for a, agent in enumerate(env.agents):
        assert actions[agent].shape == (ACT_DIMS[a],) and par_env.action_space(agent).contains(actions[agent])
    # The same actions as on the VecEnv's padded arrays, whose padded entries are 0.
    padded = np.zeros((2, 4), np.float32)
    for a, agent in enumerate(env.agents):
        padded[a, : OBS_DIMS[a]] = obs[agent]
    flat, _ = model.predict(padded, deterministic=True)
    assert flat.shape == (2, 3) and (flat[0, 1:] == 0).all()
    for a, agent in enumerate(env.agents):
        np.testing.assert_allclose(flat[a, : ACT_DIMS[a]], actions[agent], rtol=1e-6)
    par_env.step(actions)


def test_actor_and_target_actions_leave_padding_zero(trained):
    model, _, _ = trained
    sample = model.replay_buffer.sample(64)
    with th.no_grad():
        actions = model.actor(*sample.actor_inputs)
        # MATD3's target smoothing noise too (the others add none).
        targets = model._target_actions(sample.next_actor_inputs)
    assert actions.shape == targets.shape == (2, 64, 3)
    assert (actions[0, :, 1:] == 0).all() and (targets[0, :, 1:] == 0).all()
    assert (actions[1] != 0).all() and (targets[1] != 0).any()


def test_networks_learn(trained):
    model, before, _ = trained
    assert model.num_timesteps == STEPS
    assert model._n_updates == (STEPS - TINY["learning_starts"]) // N_COPIES  # one update per step past learning_starts
    unchanged = [name for name, p in model.policy.named_parameters() if th.equal(p.detach(), before[name])]
    assert not unchanged
    for key in ("train/critic_loss", "train/actor_loss"):
        assert np.isfinite(model.logger.name_to_value[key]), key
