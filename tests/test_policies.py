"""The agent-batched networks compute what a per-agent loop would."""

import numpy as np
import pytest
import torch as th
from conftest import discrete_spread, spread, tag
from torch import nn

from sb3_marl import MADDPG
from sb3_marl.common.policies import MultiAgentCritic, MultiAgentPolicy
from sb3_marl.envs import make_vec_env


def _inputs(layout, batch=7):
    g = th.Generator().manual_seed(0)
    n, o, a = layout.n_agents, layout.max_obs_dim, layout.max_act_dim
    obs = th.randn(n, batch, o, generator=g)
    state = th.randn(batch, layout.state_dim, generator=g)
    actions = th.rand(n, batch, a, generator=g) * 2 - 1
    policy_actions = (th.rand(n, batch, a, generator=g) * 2 - 1).requires_grad_(True)
    return obs, state, actions, policy_actions


def _naive_q(critic, layout, obs, state, actions, group, agent):
    """Critic ``group`` (of agent ``agent``) on one explicitly built input, layer by layer."""
    first = critic.input_layer
    parts_shared, parts_own = [], []
    if critic.critic_input == "joint":
        parts_shared = [state, actions.transpose(0, 1).reshape(state.shape[0], -1)]
    elif critic.critic_input == "own":
        parts_shared, parts_own = [state], [actions[agent]]
    else:
        parts_own = [obs[agent], actions[agent]]
    hidden = first.bias[group]
    if parts_shared:
        hidden = hidden + th.cat(parts_shared, 1) @ first.shared_weight[:, group, :]
    if parts_own:
        hidden = hidden + th.cat(parts_own, 1) @ first.own_weight[group]
    hidden = critic.activation(hidden)
    for i, layer in enumerate(critic.body.layers):
        hidden = hidden @ layer.weight[group] + layer.bias[group]
        if i < len(critic.body.layers) - 1:
            hidden = critic.activation(hidden)
    return hidden.squeeze(-1)


@pytest.mark.parametrize("mode", ["joint", "own", "local"])
@pytest.mark.parametrize("n_critics", [1, 2])
def test_critic_matches_per_agent_loop(mode, n_critics):
    layout = make_vec_env(tag).layout  # heterogeneous observation sizes
    critic = MultiAgentCritic(layout, mode, [16, 16], nn.ReLU, n_critics)
    obs, state, actions, policy_actions = _inputs(layout)
    n = layout.n_agents
    batched = critic(obs, state, actions)
    batched_pi = critic(obs, state, actions, policy_actions=policy_actions)
    for c in range(n_critics):
        for agent in range(n):
            group = c * n + agent
            th.testing.assert_close(batched[c, agent], _naive_q(critic, layout, obs, state, actions, group, agent))
            # The actor step: agent a's action from its policy, the others' from the buffer.
            replaced = actions.clone()
            replaced[agent] = policy_actions[agent]
            expected = _naive_q(critic, layout, obs, state, replaced, group, agent)
            th.testing.assert_close(batched_pi[c, agent], expected)
    # Gradient of the batched actor objective = the per-agent loop's.
    grad = th.autograd.grad(batched_pi[0].sum(), policy_actions)[0]
    for agent in range(n):
        replaced = th.cat([actions[:agent], policy_actions[agent : agent + 1], actions[agent + 1 :]])
        expected = th.autograd.grad(_naive_q(critic, layout, obs, state, replaced, agent, agent).sum(), policy_actions)[0]
        th.testing.assert_close(grad[agent], expected[agent])


@pytest.mark.parametrize("mode", ["joint", "own", "local"])
@pytest.mark.parametrize("shared", [False, True])
def test_first_critic_alone_equals_the_first_of_all(mode, shared):
    """The actor step's first critics (``first_only``, as TD3's ``q1_forward``) compute what all critics give first."""
    from sb3_marl.common.agent_groups import AgentGroups

    layout = make_vec_env(tag).layout
    groups = AgentGroups.from_agents(layout.agents) if shared else None
    critic = MultiAgentCritic(layout, mode, [16, 16], nn.ReLU, n_critics=2, groups=groups)
    obs, state, actions, policy_actions = _inputs(layout)
    for pi in (None, policy_actions):
        first = critic(obs, state, actions, policy_actions=pi, first_only=True)
        every = critic(obs, state, actions, policy_actions=pi)
        assert first.shape == (1, layout.n_agents, state.shape[0])
        assert th.equal(first[0], every[0])
    grad_first = th.autograd.grad(critic(obs, state, actions, policy_actions, first_only=True).sum(), policy_actions)[0]
    grad_every = th.autograd.grad(critic(obs, state, actions, policy_actions)[0].sum(), policy_actions)[0]
    th.testing.assert_close(grad_first, grad_every, rtol=0, atol=1e-6)


class _BatchNormReLU(nn.Module):
    """A user's activation: batch norm over the features (every agent's rows together), then ReLU."""

    def __init__(self, width: int):
        super().__init__()
        self.norm = nn.BatchNorm1d(width)

    def forward(self, x: th.Tensor) -> th.Tensor:
        return th.relu(self.norm(x.reshape(-1, x.shape[-1])).view_as(x))


class _UserLayersPolicy(MultiAgentPolicy):
    """A user's subclass: batch norm in the MLP actors, dropout in the critics."""

    def _make_actor(self, net_arch):
        actor = super()._make_actor(net_arch)
        actor.mlp.activation = _BatchNormReLU(net_arch[-1])
        return actor

    def _make_critic(self, net_arch):
        critic = super()._make_critic(net_arch)
        critic.activation = nn.Sequential(nn.Dropout(0.5), nn.ReLU())
        return critic


def _user_layers(network: nn.Module) -> list[nn.Module]:
    return [m for m in network.modules() if isinstance(m, nn.Dropout | nn.BatchNorm1d)]


def test_set_training_mode_switches_a_users_dropout_and_batch_norm():
    kwargs = {"learning_starts": 50, "batch_size": 32, "seed": 0, "policy_kwargs": {"net_arch": [16, 16]}}
    model = MADDPG(_UserLayersPolicy, spread(), **kwargs)
    policy = model.policy
    online = _user_layers(policy.actor) + _user_layers(policy.critic)
    assert len(online) == 2
    model.learn(150)
    data = model.replay_buffer.sample(32)
    batch_norm = policy.actor.mlp.activation.norm

    policy.set_training_mode(False)
    assert not policy.training and not policy.actor.training and not policy.critic.training
    assert all(not m.training for m in online)
    stats = batch_norm.running_mean.clone()
    q = policy.critic(data.observations, data.states, data.actions)
    assert th.equal(q, policy.critic(data.observations, data.states, data.actions))  # dropout off
    policy.actor(data.observations)
    assert th.equal(batch_norm.running_mean, stats)  # evaluation normalises with the running statistics

    policy.set_training_mode(True)
    assert policy.training and all(m.training for m in online)
    assert not th.equal(q, policy.critic(data.observations, data.states, data.actions))  # dropout on
    policy.actor(data.observations)
    assert not th.equal(batch_norm.running_mean, stats)

    # The targets stay in evaluation mode, with the online networks' running statistics (as TD3's)
    assert all(not m.training for m in _user_layers(policy.actor_target) + _user_layers(policy.critic_target))
    model.train(gradient_steps=1, batch_size=32)
    assert th.equal(policy.actor_target.mlp.activation.norm.running_mean, batch_norm.running_mean)


@pytest.mark.parametrize("policy, kwargs, n_switched", [
    ("MlpPolicy", {}, 0),
    ("LstmPolicy", {}, 0),
    ("TransformerPolicy", {"dropout": 0.0}, 0),
    ("TransformerPolicy", {"dropout": 0.1, "n_layers": 2}, 2),
])
def test_only_the_modules_that_read_the_mode_are_switched(policy, kwargs, n_switched):
    """The default networks compute the same in both modes: set_training_mode switches their flags and nothing else."""
    model = MADDPG(policy, spread(), seq_len=3 if policy != "MlpPolicy" else None, policy_kwargs={"net_arch": [16], **kwargs})
    switched = model.policy._mode_modules
    assert switched[:2] == [model.policy.actor, model.policy.critic] and len(switched) == 2 + n_switched


def test_movement_axes_make_mpe_actions_from_one_signed_value_per_axis():
    from sb3_marl.common.distributions import MovementAxesActions

    layout = make_vec_env(spread, seed=0).layout
    head = MovementAxesActions(layout)
    out = th.randn(layout.n_agents, 64, layout.max_act_dim, generator=th.Generator().manual_seed(0)) * 3
    env_actions = (head(out) + 1) / 2  # [-1, 1] -> the env's [0, 1]
    assert th.all(env_actions[..., 0] == 0) and th.all((env_actions >= 0) & (env_actions <= 1))
    assert th.all(env_actions[..., 1] * env_actions[..., 2] == 0) and th.all(env_actions[..., 3] * env_actions[..., 4] == 0)
    # the env moves by right - left and up - down: tanh of the differences of the last layer's outputs
    th.testing.assert_close(env_actions[..., 2] - env_actions[..., 1], th.tanh(out[..., 2] - out[..., 1]))
    th.testing.assert_close(env_actions[..., 4] - env_actions[..., 3], th.tanh(out[..., 4] - out[..., 3]))
    # saturation is of the two axes: the no-op and the idle sides sit on their bounds by design
    far = th.tensor([0.0, -5.0, 5.0, 5.0, -5.0]).expand_as(out)  # full right and full down
    assert head.saturation(head(th.zeros_like(out))) == 0 and head.saturation(head(far)) == 1


@pytest.mark.parametrize("policy", ["MlpPolicy", "LstmPolicy"])
def test_models_with_movement_axes_act_so_and_save(tmp_path, policy):
    env = make_vec_env(spread, n_copies=2, seed=0)
    extra = {"seq_len": 3} if policy != "MlpPolicy" else {}
    model = MADDPG(policy, env, learning_starts=50, batch_size=32, seed=0, **extra,
                   policy_kwargs={"net_arch": [16], "movement_axes": True}).learn(150)
    obs = env.reset()
    actions, _ = model.predict(obs, deterministic=True)
    moves = actions.reshape(2, 3, 5)
    assert (moves[..., 0] == 0).all() and (moves[..., 1] * moves[..., 2] == 0).all()
    assert 0 <= model.logger.name_to_value["train/action_saturation"] <= 1
    model.save(tmp_path / "model")
    loaded = MADDPG.load(tmp_path / "model")
    assert loaded.policy.movement_axes
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], actions)


def test_movement_axes_need_mpe_movement_actions():
    from toy_envs import ToyEnv

    with pytest.raises(ValueError, match=r"MPE's continuous movement actions.*agents \['agent_0', 'agent_1'\]"):
        MADDPG("MlpPolicy", make_vec_env(lambda: ToyEnv(n_agents=2)), policy_kwargs={"movement_axes": True})
    with pytest.raises(ValueError, match="the actions are discrete"):
        MADDPG("MlpPolicy", make_vec_env(discrete_spread), policy_kwargs={"movement_axes": True})
