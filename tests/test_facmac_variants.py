"""The paper's FACMAC variants: simulated utilities (Fig. 5) and the staged mixer schedule (Fig. 6)."""

import numpy as np
import pytest
import torch as th
from conftest import TINY, team_spread
from toy_envs import ToyEnv

from sb3_marl import FACMAC, IDDPG
from sb3_marl.envs import make_vec_env

VARIANTS = {"simulated": {"utilities": "simulated"}, "staged": {"mixer_start": 120}}


def team_toy(n_agents: int):
    return make_vec_env(lambda: ToyEnv(n_agents=n_agents, obs_dims=(2, 4, 3)[:n_agents], team_reward=True), seed=0)


def explicit_q_tot(critic, obs, state, actions):
    """Q_tot^a agent by agent, as the paper trains: a's critic evaluates each agent b's pair, one b at a time."""
    n = obs.shape[0]
    per_agent = []
    for a in range(n):
        utilities = []
        for b in range(n):
            # every critic reads agent b's observation and action; keep critic a's value
            q_b = critic.utilities(obs[b].expand(n, -1, -1), state, actions[b].expand(n, -1, -1))[0]
            utilities.append(q_b[a])
        per_agent.append(critic.mixer(th.stack(utilities), state))
    return th.stack(per_agent)


@pytest.mark.parametrize("n_agents", [2, 3])
@pytest.mark.parametrize("mixer", ["nonmonotonic", "monotonic", "vdn"])
def test_simulated_q_tot_is_the_per_agent_computation(n_agents, mixer):
    model = FACMAC("MlpPolicy", team_toy(n_agents), utilities="simulated", seed=0,
                   **{**TINY, "policy_kwargs": {"net_arch": [16, 16], "mixer": mixer}})
    critic, lay = model.critic, model.agent_layout
    th.manual_seed(1)
    obs = th.randn(n_agents, 7, lay.max_obs_dim)
    state = th.randn(7, lay.state_dim)
    actions = th.randn(n_agents, 7, lay.max_act_dim, requires_grad=True)

    batched = critic.simulated(obs, state, actions)
    explicit = explicit_q_tot(critic, obs, state, actions)
    assert batched.shape == (n_agents, 7)
    th.testing.assert_close(batched, explicit, rtol=1e-5, atol=1e-6)
    params = [p for p in critic.parameters() if p.requires_grad]
    grads = th.autograd.grad(batched.pow(2).sum(), [actions, *params], allow_unused=True)
    expected = th.autograd.grad(explicit.pow(2).sum(), [actions, *params], allow_unused=True)
    for got, want in zip(grads, expected, strict=True):
        assert (got is None) == (want is None)
        if got is not None:
            th.testing.assert_close(got, want, rtol=1e-4, atol=1e-6)
    # Q_tot^a differs between agents (each simulates with its own critic), and the default FACMAC mixes one Q_tot
    assert not th.allclose(batched[0], batched[1])


def test_simulated_actor_step_moves_each_actor_by_its_own_q_tot():
    model = FACMAC("MlpPolicy", team_toy(3), utilities="simulated", seed=0, **TINY).learn(80)
    data = model.replay_buffer.sample(16)
    loss, n_terms = model._actor_loss(data)
    assert n_terms == 3
    grads = th.autograd.grad(loss, list(model.actor.parameters()))
    # Explicitly: actor a's gradient comes from -mean(Q_tot^a) with every action from the current policies
    actions = model.actor(*data.actor_inputs)
    explicit = []
    for a in range(3):
        joint = actions.detach().clone()
        joint[a] = actions[a]
        q_tot_a = model.critic.simulated(data.observations, data.states, joint)[a]
        explicit.append(-q_tot_a.mean())
    expected = th.autograd.grad(sum(explicit), list(model.actor.parameters()))
    for got, want in zip(grads, expected, strict=True):
        th.testing.assert_close(got, want, rtol=1e-5, atol=1e-7)


def test_staged_mixer_is_frozen_until_mixer_start():
    model = FACMAC("MlpPolicy", make_vec_env(team_spread, seed=0), mixer_start=120, seed=0, **TINY)
    initial = {k: v.clone() for k, v in model.critic.mixer.state_dict().items()}
    initial_target = {k: v.clone() for k, v in model.critic_target.mixer.state_dict().items()}
    stages = []
    train = model.train

    def recorded(gradient_steps, batch_size=256):
        stages.append((model.num_timesteps, model.mixer_in_use))
        train(gradient_steps, batch_size)

    model.train = recorded
    model.learn(119)
    assert stages[0] == (51, False) and stages[-1] == (119, False)  # SB3 trains once past learning_starts
    assert all(th.equal(v, initial[k]) for k, v in model.critic.mixer.state_dict().items())
    assert all(th.equal(v, initial_target[k]) for k, v in model.critic_target.mixer.state_dict().items())
    assert model.logger.name_to_value["train/facmac_stage"] == 1
    utilities_before = [p.clone() for p in model.critic.utilities.parameters()]
    model.learn(30, reset_num_timesteps=False)
    # The switch is exactly at step 120: the update after that step is the first of the second stage.
    assert next(step for step, in_use in stages if in_use) == 120 and (119, False) in stages
    assert all(not th.equal(v, initial[k]) for k, v in model.critic.mixer.state_dict().items())
    assert all(not th.equal(a, b) for a, b in zip(utilities_before, model.critic.utilities.parameters(), strict=True))
    assert model.logger.name_to_value["train/facmac_stage"] == 2


def test_staged_switch_survives_save_and_load(tmp_path):
    model = FACMAC("MlpPolicy", make_vec_env(team_spread, seed=0), mixer_start=120, seed=0, **TINY).learn(100)
    model.save(tmp_path / "staged")
    loaded = FACMAC.load(tmp_path / "staged", env=make_vec_env(team_spread, seed=1))
    assert loaded.mixer_start == 120 and loaded.num_timesteps == 100 and not loaded.mixer_in_use
    mixer = {k: v.clone() for k, v in loaded.critic.mixer.state_dict().items()}
    loaded.learn(19, reset_num_timesteps=False)
    assert all(th.equal(v, mixer[k]) for k, v in loaded.critic.mixer.state_dict().items())
    loaded.learn(5, reset_num_timesteps=False)
    assert loaded.mixer_in_use and not all(th.equal(v, mixer[k]) for k, v in loaded.critic.mixer.state_dict().items())


def test_staged_first_stage_actor_gradient_is_iddpgs():
    env = make_vec_env(team_spread, seed=0)
    staged = FACMAC("MlpPolicy", env, mixer_start=10_000, seed=0, **TINY).learn(80)
    iddpg = IDDPG("MlpPolicy", make_vec_env(team_spread, seed=0), seed=0, **TINY)
    iddpg.actor.load_state_dict(staged.actor.state_dict())
    # FACMAC's utilities are IDDPG's local critics: the same parameters under another prefix
    iddpg.critic.load_state_dict(staged.critic.utilities.state_dict())
    data = staged.replay_buffer.sample(32)
    ours = th.autograd.grad(staged._actor_loss(data)[0], list(staged.actor.parameters()))
    theirs = th.autograd.grad(iddpg._actor_loss(data)[0], list(iddpg.actor.parameters()))
    for got, want in zip(ours, theirs, strict=True):
        th.testing.assert_close(got, want, rtol=1e-6, atol=1e-8)
    # and the critics' first-stage loss is IDDPG's TD loss on the team reward, against the local targets
    iddpg.critic_target.load_state_dict(staged.critic_target.utilities.state_dict())
    iddpg.actor_target.load_state_dict(staged.actor_target.state_dict())
    th.testing.assert_close(staged._critic_loss(data)[0], iddpg._critic_loss(data)[0], rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_variants_save_load_and_seeds(tmp_path, variant):
    def train(seed):
        return FACMAC("MlpPolicy", make_vec_env(team_spread, seed=0), seed=seed, **VARIANTS[variant], **TINY).learn(150)

    model, again, other = train(0), train(0), train(1)
    params = model.get_parameters()["policy"]
    for key, value in params.items():
        th.testing.assert_close(again.get_parameters()["policy"][key], value, rtol=0, atol=0)
    assert any(not th.equal(other.get_parameters()["policy"][k], v) for k, v in params.items())
    model.save(tmp_path / "model")
    loaded = FACMAC.load(tmp_path / "model")
    assert (loaded.utilities, loaded.mixer_start) == (model.utilities, model.mixer_start)
    obs = make_vec_env(team_spread, seed=5).reset()
    np.testing.assert_array_equal(loaded.predict(obs)[0], model.predict(obs)[0])
    for key, value in params.items():
        th.testing.assert_close(loaded.get_parameters()["policy"][key], value, rtol=0, atol=0)


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_variants_refuse_individual_rewards(variant):
    with pytest.raises(ValueError, match="shared by the team.*SimpleTunnelEnv gives each agent its own reward"):
        FACMAC("MlpPolicy", "simple-tunnel-3a", **VARIANTS[variant])


@pytest.mark.parametrize("kwargs,match", [({"utilities": "own"}, "utilities must be one of"),
                                          ({"mixer_start": -1}, "mixer_start"), ({"mixer_start": 1.5}, "mixer_start")])
def test_bad_variant_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FACMAC("MlpPolicy", team_spread(), **kwargs)
