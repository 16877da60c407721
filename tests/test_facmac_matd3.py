import numpy as np
import pytest
import torch as th
from conftest import TINY, spread, team_spread

from sb3_marl import FACMAC, MATD3
from sb3_marl.envs import make_vec_env
from sb3_marl.facmac import MixingNetwork

TEAM_ENVS = ["predator-prey", "spread-3a", "spread-6a", "spread-9a", "tunnel"]


@pytest.mark.parametrize("n_envs", [1, 2])
def test_facmac_runs_on_mpe2_spread(n_envs):
    model = FACMAC("MlpPolicy", make_vec_env(team_spread, n_copies=n_envs, seed=0), seed=0, **TINY).learn(200)
    assert model.num_timesteps == 200 and model._n_updates > 0
    assert np.isfinite(model.logger.name_to_value["train/critic_loss"])


@pytest.mark.parametrize("algo", [FACMAC, MATD3])
@pytest.mark.parametrize("name", TEAM_ENVS)
def test_run_on_team_scenarios(algo, name):
    env = make_vec_env(name, n_copies=2, seed=0, env_kwargs={"max_cycles": 25})
    model = algo("MlpPolicy", env, seed=0, **TINY)
    before = {key: p.detach().clone() for key, p in model.policy.named_parameters()}
    model.learn(200)
    # 100 steps of each of the 2 copies: one update per step past learning_starts=50, 4 episodes of 25 per copy.
    assert model.num_timesteps == 200 and model._n_updates == (200 - 50) // 2
    assert len(model.ep_info_buffer) == 8 and all(ep["l"] == 25 for ep in model.ep_info_buffer)
    for ep in model.ep_info_buffer:  # a team reward: every agent got the same return, the team's share
        returns = list(ep["agent_returns"].values())
        assert np.isfinite(ep["r"]) and np.allclose(returns, ep["r"] / len(returns))
    for key in ("train/critic_loss", "train/actor_loss"):
        assert np.isfinite(model.logger.name_to_value[key]), key
    # Every network learned: actors, critics (FACMAC's mixer too) and their targets.
    unchanged = [key for key, p in model.policy.named_parameters() if th.equal(p.detach(), before[key])]
    assert not unchanged


@pytest.mark.parametrize("mixer", ["nonmonotonic", "monotonic", "vdn"])
def test_facmac_save_load_and_seeds(tmp_path, mixer):
    def train(seed):
        kwargs = {**TINY, "policy_kwargs": {"net_arch": [16], "mixer": mixer}}
        model = FACMAC("MlpPolicy", make_vec_env(team_spread), seed=seed, **kwargs)
        return model.learn(150)

    model, again, other = train(0), train(0), train(1)
    params = model.get_parameters()["policy"]
    for key, value in params.items():
        th.testing.assert_close(again.get_parameters()["policy"][key], value, rtol=0, atol=0)
    assert any(not th.equal(other.get_parameters()["policy"][k], v) for k, v in params.items())
    model.save(tmp_path / "facmac")
    loaded = FACMAC.load(tmp_path / "facmac", env=None)
    assert loaded.policy.mixer == mixer
    obs = make_vec_env(team_spread, seed=5).reset()
    np.testing.assert_array_equal(loaded.predict(obs)[0], model.predict(obs)[0])
    q_args = (th.randn(3, 4), th.randn(4, 54))
    th.testing.assert_close(loaded.critic.mixer(*q_args), model.critic.mixer(*q_args), rtol=0, atol=0)


def _mixer_grads(mixer: str) -> th.Tensor:
    th.manual_seed(0)
    net = MixingNetwork(n_agents=4, state_dim=6, mixer=mixer)
    qs = (th.randn(4, 512) * 5).requires_grad_(True)
    q_tot = net(qs, th.randn(512, 6) * 3)
    return th.autograd.grad(q_tot.sum(), qs)[0]  # dQ_tot / dQ_a for every sample and agent


def test_monotonic_mixer_is_non_decreasing():
    assert (_mixer_grads("monotonic") >= 0).all()
    # The same, by finite differences: raising any Q_a never lowers Q_tot.
    th.manual_seed(1)
    net = MixingNetwork(n_agents=3, state_dim=5, mixer="monotonic")
    qs, state = th.randn(3, 256), th.randn(256, 5)
    base = net(qs, state)
    for agent in range(3):
        bumped = qs.clone()
        bumped[agent] += 0.5
        assert (net(bumped, state) >= base - 1e-6).all()


def test_default_mixer_is_unconstrained():
    model = FACMAC("MlpPolicy", team_spread(), **TINY)
    assert model.policy.mixer == "nonmonotonic"
    # Somewhere raising an agent's utility lowers Q_tot: the default mixer is not monotonic.
    assert (_mixer_grads("nonmonotonic") < 0).any()


def test_vdn_mixer_sums():
    net = MixingNetwork(n_agents=3, state_dim=5, mixer="vdn")
    qs = th.randn(3, 8)
    th.testing.assert_close(net(qs, th.randn(8, 5)), qs.sum(0))


def test_facmac_refuses_individual_rewards():
    with pytest.raises(ValueError, match="shared by the team.*SimpleTunnelEnv gives each agent its own reward"):
        FACMAC("MlpPolicy", "simple-tunnel-3a")
    # mpe2 spread's default local_ratio=0.5 gives each agent its own collision penalty: caught when it happens.
    model = FACMAC("MlpPolicy", make_vec_env(spread, seed=0), seed=0, **{**TINY, "learning_starts": 1000})
    with pytest.raises(ValueError, match="agents received different rewards.*local_ratio=0"):
        model.learn(1000)


def test_matd3_delays_actor_updates():
    model = MATD3("MlpPolicy", make_vec_env(spread, seed=0), policy_delay=3, seed=0, **TINY).learn(60)
    counts = {"actor": 0, "critic": 0}
    for name in counts:
        optimizer = getattr(model, name).optimizer
        step = optimizer.step

        def counted(*args, _step=step, _name=name, **kwargs):
            counts[_name] += 1
            return _step(*args, **kwargs)

        optimizer.step = counted
    target_before = [p.clone() for p in model.actor_target.parameters()]
    model._n_updates = 0
    model.train(gradient_steps=2, batch_size=16)
    # No actor update yet, and the targets wait with it.
    assert counts == {"actor": 0, "critic": 2}
    assert all(th.equal(a, b) for a, b in zip(target_before, model.actor_target.parameters(), strict=True))
    model.train(gradient_steps=10, batch_size=16)
    assert counts == {"actor": 4, "critic": 12}  # updates 3, 6, 9, 12


def test_matd3_smooths_target_actions():
    model = MATD3("MlpPolicy", make_vec_env(spread, seed=0), target_policy_noise=1.0, target_noise_clip=0.05, **TINY)
    obs = th.zeros(3, 500, 18)
    noisy = model._target_actions((obs,))
    clean = model.actor_target(obs)
    diff = (noisy - clean).abs()
    assert diff.max() <= 0.05 + 1e-6 and (diff > 0).float().mean() > 0.9
    assert np.isclose(diff.max().item(), 0.05, atol=1e-6)  # noise of std 1 clipped at 0.05: the clip is hit
    assert model.critic.n_critics == 2


@pytest.mark.parametrize("mode", ["joint", "own", "local"])
def test_matd3_critic_inputs(tmp_path, mode):
    model = MATD3("MlpPolicy", make_vec_env(spread, seed=0), critic_input=mode, seed=0, **TINY).learn(100)
    assert model.critic.critic_input == mode
    model.save(tmp_path / "matd3")
    assert MATD3.load(tmp_path / "matd3").critic.critic_input == mode
    with pytest.raises(ValueError, match="critic_input"):
        MATD3("MlpPolicy", spread(), critic_input="shared")
