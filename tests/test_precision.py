"""``precision="bf16"``: the updates' matrix products in bfloat16, everything else in fp32."""

import numpy as np
import pytest
import torch as th
from conftest import TINY, spread, team_spread

from sb3_marl import FACMAC, IDDPG, MADDPG, MADDPG_L, MATD3
from sb3_marl.envs import make_vec_env

POLICIES = ["MlpPolicy", "LstmPolicy", "AttentionPolicy", "TransformerPolicy"]
SMALL = {**TINY, "policy_kwargs": {"net_arch": [16, 16], "hidden_size": 16, "ff_dim": 32}}


def _model(algo, policy, precision, **kwargs):
    env_fn = team_spread if algo is FACMAC else spread
    extra = {"seq_len": 3} if policy != "MlpPolicy" else {}
    settings = SMALL if policy != "MlpPolicy" else TINY
    settings = {**settings, **kwargs}
    return algo(policy, make_vec_env(env_fn, n_envs=2, seed=0), seed=0, precision=precision, **extra, **settings)


@pytest.mark.parametrize("algo", [MADDPG, MADDPG_L, IDDPG, MATD3, FACMAC])
@pytest.mark.parametrize("policy", POLICIES)
def test_bf16_trains_saves_and_loads(tmp_path, algo, policy):
    model = _model(algo, policy, "bf16").learn(120)
    for param in model.policy.parameters():
        assert param.dtype == th.float32 and th.isfinite(param).all()  # fp32 master weights
    assert all(
        value.dtype == th.float32 for state in model.critic.optimizer.state.values() for value in state.values()
    ), "optimizer state in fp32"
    model.save(tmp_path / "model")
    loaded = algo.load(tmp_path / "model")
    assert loaded.precision == "bf16"
    obs = model.env.reset()
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    loaded.set_env(model.env)
    loaded.learn(60, reset_num_timesteps=False)


@pytest.mark.parametrize("policy", ["MlpPolicy", "TransformerPolicy"])
def test_bf16_products_with_fp32_outputs(policy):
    """Inside the update's autocast the hidden layers compute in bfloat16, the networks' outputs (Q, actions) in fp32."""
    model = _model(MADDPG, policy, "bf16").learn(60)
    data = model.replay_buffer.sample(8)
    hidden = []
    model.critic.body.layers[0].register_forward_hook(lambda module, inputs, output: hidden.append(output.dtype))
    with model._autocast():
        q = model.critic(data.observations, data.states, data.actions)
        actions = model.actor(*data.actor_inputs)
    assert hidden == [th.bfloat16]
    assert q.dtype == th.float32 and actions.dtype == th.float32


def test_bf16_gradients_are_close_to_fp32():
    """On one batch, the bfloat16 update's losses and gradients point where the fp32 update's do."""
    model = _model(MADDPG, "MlpPolicy", "bf16", learning_starts=200).learn(200)
    data = model.replay_buffer.sample(64)

    def loss_and_gradient(loss_fn, params, bf16):
        with th.autocast("cpu", dtype=th.bfloat16, enabled=bf16):
            loss = loss_fn(data)[0]
        return loss.item(), th.cat([g.flatten() for g in th.autograd.grad(loss, params)])

    for loss_fn, net in ((model._critic_loss, model.critic), (model._actor_loss, model.actor)):
        params = list(net.parameters())
        (loss, grad), (loss_bf16, grad_bf16) = (loss_and_gradient(loss_fn, params, bf16) for bf16 in (False, True))
        assert not th.equal(grad, grad_bf16)  # the products did run in bfloat16
        assert abs(loss_bf16 - loss) <= 0.02 * abs(loss)
        assert th.nn.functional.cosine_similarity(grad, grad_bf16, dim=0) > 0.99


def test_precision_errors():
    with pytest.raises(ValueError, match="precision must be one of"):
        MADDPG("MlpPolicy", make_vec_env(spread), precision="fp16")
