"""The agent-batched networks compute what a per-agent loop would."""

import pytest
import torch as th
from conftest import tag
from torch import nn

from sb3_marl.common.policies import MultiAgentCritic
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
