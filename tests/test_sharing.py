"""Parameter sharing: agents of a group share one actor and/or critic, stacked along the batch."""

import numpy as np
import pytest
import torch as th
from conftest import ALGOS, POLICIES, TINY, discrete_spread, discrete_tag, for_policy, tag, team_spread

from sb3_marl import FACMAC, MADDPG, MATD3
from sb3_marl.common.agent_groups import AgentGroups
from sb3_marl.envs import make_vec_env

MODES = ["none", "actors", "critics", "all"]
SEQUENCE_TINY = {**TINY, "seq_len": 3, "policy_kwargs": {"net_arch": [16], "hidden_size": 16, "ff_dim": 16}}


def _with(kwargs, **policy_kwargs):
    return {**kwargs, "policy_kwargs": {**kwargs["policy_kwargs"], **policy_kwargs}}


def _n_params(module):
    return sum(p.numel() for p in module.parameters())


def test_groups_by_name_and_explicit():
    groups = AgentGroups.from_agents(["adversary_0", "adversary_1", "agent_0", "leadadversary_0", "speaker"])
    assert groups.names == ("adversary", "agent", "leadadversary", "speaker")
    assert groups.group_of == (0, 0, 1, 2, 3) and groups.position == (0, 1, 0, 0, 0) and groups.size == 2
    explicit = AgentGroups.from_agents(["a_0", "b_0", "a_1"], {"x": ["a_0", "a_1"], "y": ["b_0"]})
    assert explicit.group_of == (0, 1, 0) and explicit.position == (0, 0, 1)
    with pytest.raises(ValueError, match=r"exactly once: unknown \['c'\], listed more than once \['a_0'\], missing \['b_0'\]"):
        AgentGroups.from_agents(["a_0", "b_0"], {"x": ["a_0", "a_0", "c"]})


def test_share_parameters_must_be_known():
    with pytest.raises(ValueError, match="share_parameters must be one of"):
        MADDPG("MlpPolicy", tag(), **_with(TINY, share_parameters="agents"))


@pytest.mark.parametrize("policy", ["MlpPolicy", "LstmPolicy"])
def test_shared_model_holds_one_network_per_group(policy):
    # spread: 3 agents, one group of k = 3; twin critics, joint input
    tiny = TINY if policy == "MlpPolicy" else for_policy(policy, SEQUENCE_TINY)
    separate = MATD3(policy, discrete_spread(), **tiny)
    shared = MATD3(policy, discrete_spread(), **_with(tiny, share_parameters="all"))
    shared_no_id = MATD3(policy, discrete_spread(), **_with(tiny, share_parameters="all", agent_id=False))
    k, width = 3, tiny["policy_kwargs"]["net_arch"][0] if policy == "MlpPolicy" else 16
    # One network for 3 agents, plus the id inputs' weights of the first layer (LSTM: its 4 gates)
    id_weights = k * width * (4 if policy == "LstmPolicy" else 1)
    assert _n_params(separate.actor) == 3 * _n_params(shared_no_id.actor)
    assert _n_params(shared.actor) == _n_params(separate.actor) // 3 + id_weights
    critic_id_weights = 2 * k * TINY["policy_kwargs"]["net_arch"][0]  # two critics, each reads the id
    assert _n_params(separate.critic) == 3 * _n_params(shared_no_id.critic)
    assert _n_params(shared.critic) == _n_params(separate.critic) // 3 + critic_id_weights
    counts = shared.policy.n_parameters()
    assert counts == {"actor": _n_params(shared.actor), "critic": _n_params(shared.critic)}


def _mlp(x, layers, group):
    for i, layer in enumerate(layers):
        x = x @ layer.weight[group] + layer.bias[group, 0]
        if i < len(layers) - 1:
            x = th.relu(x)
    return x


def test_shared_actor_equals_its_network_per_agent():
    # tag: adversary_0..2 share one actor, agent_0 has its own (unequal groups: the padded gather path)
    model = MADDPG("MlpPolicy", tag(), **_with(TINY, share_parameters="actors"))
    lay, actor = model.agent_layout, model.actor
    obs = th.randn(lay.n_agents, 7, lay.max_obs_dim)
    batched = actor(obs)
    groups = model.policy.actor_groups
    for a in range(lay.n_agents):
        one_hot = th.zeros(7, groups.size)
        one_hot[:, groups.position[a]] = 1.0
        x = th.cat([obs[a], one_hot], dim=1)
        expected = th.tanh(_mlp(x, actor.mlp.layers, groups.group_of[a])) * actor.action_head.width_mask[a]
        th.testing.assert_close(batched[a], expected)


@pytest.mark.parametrize("critic_input", ["joint", "own", "local"])
def test_shared_critic_equals_its_network_per_agent(critic_input):
    model = MATD3("MlpPolicy", tag(), critic_input=critic_input, **_with(TINY, share_parameters="critics"))
    lay, critic = model.agent_layout, model.critic
    batch, groups = 5, model.policy.critic_groups
    obs, state = th.randn(lay.n_agents, batch, lay.max_obs_dim), th.randn(batch, lay.state_dim)
    actions, policy_actions = th.rand(2, lay.n_agents, batch, lay.act_width) * th.as_tensor(lay.width_mask())[:, None]
    q, q_policy = critic(obs, state, actions), critic(obs, state, actions, policy_actions=policy_actions)
    weights = critic.input_layer
    for c in range(2):
        for a in range(lay.n_agents):
            column = c * groups.n_groups + groups.group_of[a]
            one_hot = th.zeros(batch, groups.size)
            one_hot[:, groups.position[a]] = 1.0
            for acts, result in ((actions, q), (actions.clone(), q_policy)):
                if result is q_policy:
                    acts[a] = policy_actions[a]
                parts = {
                    "joint": [state, acts.transpose(0, 1).reshape(batch, -1), one_hot],
                    "own": [state, acts[a], one_hot],
                    "local": [obs[a], acts[a], one_hot],
                }[critic_input]
                x = th.cat(parts, dim=1)
                shared_dim = weights.shared_weight.shape[0] if weights.shared_weight is not None else 0
                w = th.cat([w for w in (
                    weights.shared_weight[:, column] if shared_dim else None,
                    weights.own_weight[column] if weights.own_weight is not None else None,
                ) if w is not None])
                hidden = th.relu(x @ w + weights.bias[column, 0])
                expected = _mlp(hidden, critic.body.layers, column).squeeze(-1)
                th.testing.assert_close(result[c, a], expected, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_fn", [tag, discrete_tag])
def test_run_save_load_with_sharing(algo, mode, env_fn, tmp_path):
    env = make_vec_env(env_fn, n_copies=2, seed=0)
    model = algo("MlpPolicy", env, seed=0, **_with(TINY, share_parameters=mode))
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(150)
    assert all(not th.equal(b, p) for b, p in zip(before, model.policy.parameters(), strict=True))
    obs = env.reset()
    expected, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "model")
    loaded = algo.load(tmp_path / "model", env=env)
    assert loaded.policy.share_parameters == mode and loaded.policy.actor_groups == model.policy.actor_groups
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], expected)


@pytest.mark.parametrize("mode", ["actors", "all"])
def test_sharing_seeds_reproduce(mode):
    def params(seed):
        model = MADDPG("MlpPolicy", make_vec_env(discrete_tag, seed=0), seed=seed, **_with(TINY, share_parameters=mode))
        return [p.detach().numpy().copy() for p in model.learn(150).policy.parameters()]

    first, again = params(3), params(3)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("policy", POLICIES)
def test_sequence_and_facmac_with_sharing(policy, tmp_path):
    tiny = TINY if policy == "MlpPolicy" else for_policy(policy, SEQUENCE_TINY)
    env = make_vec_env(lambda: team_spread(3), seed=0)
    model = FACMAC(policy, env, seed=0, utilities="simulated", **_with(tiny, share_parameters="all"))
    model.learn(150)
    obs = env.reset()
    expected, _ = model.predict(obs)
    model.save(tmp_path / "model")
    np.testing.assert_array_equal(FACMAC.load(tmp_path / "model").predict(obs)[0], expected)
