"""
``precision``: the update's matrix products in bfloat16 in the networks where that pays on this hardware
(``"bf16"``) or as a dict names them, everything else in fp32.
"""

import numpy as np
import pytest
import torch as th
from conftest import POLICIES, TINY, for_policy, spread, team_spread

from sb3_marl import FACMAC, IDDPG, MADDPG, MADDPG_L, MATD3
from sb3_marl.envs import make_vec_env

SMALL = {**TINY, "policy_kwargs": {"net_arch": [16, 16], "hidden_size": 16, "ff_dim": 32}}
#: every network in bfloat16, on any hardware (emulated where it has no bfloat16 units: slow, and warned of)
ALL_BF16 = {"actor": "bf16", "critic": "bf16"}
pytestmark = pytest.mark.filterwarnings("ignore:precision=.*run emulated")


def _model(algo, policy, precision, **kwargs):
    env_fn = team_spread if algo is FACMAC else spread
    extra = {"seq_len": 3} if policy != "MlpPolicy" else {}
    settings = for_policy(policy, SMALL) if policy != "MlpPolicy" else TINY
    settings = {**settings, **kwargs}
    return algo(policy, make_vec_env(env_fn, n_copies=2, seed=0), seed=0, precision=precision, **extra, **settings)


@pytest.mark.slow
@pytest.mark.parametrize("algo", [MADDPG, MADDPG_L, IDDPG, MATD3, FACMAC])
@pytest.mark.parametrize("policy", POLICIES)
def test_bf16_trains_saves_and_loads(tmp_path, algo, policy):
    model = _model(algo, policy, ALL_BF16).learn(120)
    for param in model.policy.parameters():
        assert param.dtype == th.float32 and th.isfinite(param).all()  # fp32 master weights
    assert all(
        value.dtype == th.float32 for state in model.critic.optimizer.state.values() for value in state.values()
    ), "optimizer state in fp32"
    model.save(tmp_path / "model")
    loaded = algo.load(tmp_path / "model")
    assert loaded.precision == ALL_BF16 and loaded.bf16_networks == {"actor", "critic"}
    obs = model.env.reset()
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    loaded.set_env(model.env)
    loaded.learn(60, reset_num_timesteps=False)


@pytest.mark.parametrize("policy", ["MlpPolicy", "TransformerPolicy"])
def test_bf16_products_with_fp32_outputs(policy):
    """Inside the update's autocast the hidden layers compute in bfloat16, the networks' outputs (Q, actions) in fp32."""
    model = _model(MADDPG, policy, ALL_BF16).learn(60)
    data = model.replay_buffer.sample(8)
    hidden = []
    model.critic.body.layers[0].register_forward_hook(lambda module, inputs, output: hidden.append(output.dtype))
    with model._autocast("critic"):
        q = model.critic(data.observations, data.states, data.actions)
    with model._autocast("actor"):
        actions = model.actor(*data.actor_inputs)
    assert hidden == [th.bfloat16]
    assert q.dtype == th.float32 and actions.dtype == th.float32


def test_bf16_gradients_are_close_to_fp32():
    """On one batch, the bfloat16 update's losses and gradients point where the fp32 update's do."""
    model = _model(MADDPG, "MlpPolicy", ALL_BF16, learning_starts=200).learn(200)
    data = model.replay_buffer.sample(64)

    def loss_and_gradient(loss_fn, params, networks):
        model.bf16_networks = networks
        with model._autocast("critic"):  # as `train` calls the losses
            loss = loss_fn(data)[0]
        return loss.item(), th.cat([g.flatten() for g in th.autograd.grad(loss, params)])

    for loss_fn, net in ((model._critic_loss, model.critic), (model._actor_loss, model.actor)):
        params = list(net.parameters())
        (loss, grad), (loss_bf16, grad_bf16) = (
            loss_and_gradient(loss_fn, params, networks) for networks in (frozenset(), frozenset(ALL_BF16))
        )
        assert not th.equal(grad, grad_bf16)  # the products did run in bfloat16
        assert abs(loss_bf16 - loss) <= 0.02 * abs(loss)
        assert th.nn.functional.cosine_similarity(grad, grad_bf16, dim=0) > 0.99


def test_precision_errors():
    with pytest.raises(ValueError, match="precision must be one of"):
        MADDPG("MlpPolicy", make_vec_env(spread), precision="fp16")
    for bad in ({"actor": "fp16"}, {"mixer": "bf16"}):
        with pytest.raises(ValueError, match=r"A precision dict maps the networks \('actor', 'critic'\)"):
            MADDPG("MlpPolicy", make_vec_env(spread), precision=bad)


def _networks(algo, policy, env, **kwargs):
    return algo(policy, env, buffer_size=1000, learning_starts=10, precision="bf16", **kwargs).bf16_networks


def test_bf16_runs_where_it_pays(monkeypatch):
    """On hardware with bfloat16 units, "bf16" autocasts the measured gains only (docs/benchmarks.md)."""
    monkeypatch.setattr("sb3_marl.common.precision.bf16_is_native", lambda device: True)
    # the critics that read 400 features or more: the joint ones at 9 agents
    assert _networks(MADDPG, "MlpPolicy", "spread-9a") == {"critic"}
    assert _networks(MADDPG_L, "MlpPolicy", "spread-9a") == {"critic"}
    assert _networks(MATD3, "MlpPolicy", "spread-9a") == {"critic"}
    assert _networks(MADDPG, "MlpPolicy", "spread-3a") == set()
    assert _networks(IDDPG, "MlpPolicy", "spread-9a") == set()  # one agent's observation and action: small
    assert _networks(FACMAC, "MlpPolicy", "spread-9a") == set()  # so too FACMAC's utilities (its mixer: fp32)
    # the LSTM actor from seq_len 20; the attention actors never
    assert _networks(MADDPG, "LstmPolicy", "spread-3a", seq_len=20) == {"actor"}
    assert _networks(MADDPG, "LstmPolicy", "spread-9a", seq_len=50) == {"actor", "critic"}
    assert _networks(MADDPG, "LstmPolicy", "spread-3a", seq_len=5) == set()
    for policy in ("AttentionPolicy", "TransformerPolicy"):
        assert _networks(MADDPG, policy, "predator-prey", seq_len=20) == set()


def test_bf16_without_native_units_trains_in_fp32(tmp_path, monkeypatch):
    """Where bfloat16 products are emulated (this project's AVX2 CI machine), "bf16" warns and trains in fp32."""
    monkeypatch.setattr("sb3_marl.common.precision.bf16_is_native", lambda device: True)
    _model(MADDPG, "MlpPolicy", "bf16").save(tmp_path / "model")
    monkeypatch.setattr("sb3_marl.common.precision.bf16_is_native", lambda device: False)
    with pytest.warns(UserWarning, match="no native bfloat16 products.*every network trains in fp32 here"):
        model = _model(MADDPG, "MlpPolicy", "bf16").learn(150)
    assert model.bf16_networks == set()
    fp32 = _model(MADDPG, "MlpPolicy", "fp32").learn(150)
    for param, reference in zip(model.policy.parameters(), fp32.policy.parameters(), strict=True):
        assert th.equal(param, reference)
    with pytest.warns(UserWarning, match="no native bfloat16"):  # decided again on the hardware it loads on
        assert MADDPG.load(tmp_path / "model").bf16_networks == set()
