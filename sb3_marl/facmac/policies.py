"""FACMAC's critic: per-agent utilities Q_a(o_a, u_a) mixed into Q_tot by a state-conditioned network."""

from typing import Any

import torch as th
from torch import nn

from sb3_marl.common.agent_groups import AgentGroups
from sb3_marl.common.agent_layout import AgentLayout
from sb3_marl.common.policies import AgentNetwork, MultiAgentCritic, MultiAgentPolicy
from sb3_marl.common.sequence import SEQUENCE_POLICIES, AttentionPolicy, GruPolicy, LstmPolicy, TransformerPolicy
from sb3_marl.common.torch_layers import full_precision

MIXERS = ("nonmonotonic", "monotonic", "vdn")


def _per_sample_product(a: th.Tensor, b: th.Tensor) -> th.Tensor:
    """``th.bmm(a, b)`` as a broadcast multiply and sum: (batch, k, m) by (batch, m, e) -> (batch, k, e)."""
    return (a.unsqueeze(-1) * b.unsqueeze(1)).sum(dim=2)


class MixingNetwork(nn.Module):
    """
    The mixer g_psi(s, Q_1..Q_n) of FACMAC (Peng et al., 2021), its weights produced by hypernetworks on the state.

    As in QMIX: ``Q_tot = w2(s) · elu(W1(s) Q + b1(s)) + V(s)``.

    :param n_agents: number of agents
    :param state_dim: size of the global state
    :param mixer: ``"nonmonotonic"`` (FACMAC's default: the hypernetworks' weights are used as they are),
        ``"monotonic"`` (QMIX: absolute values, so Q_tot is non-decreasing in each Q_a) or ``"vdn"``
        (Q_tot = sum of the Q_a; no parameters)
    :param embed_dim: width of the mixing layer
    :param hypernet_dim: hidden width of the hypernetworks
    """

    def __init__(
        self, n_agents: int, state_dim: int, mixer: str = "nonmonotonic", embed_dim: int = 32, hypernet_dim: int = 64
    ):
        super().__init__()
        if mixer not in MIXERS:
            raise ValueError(f"Unknown mixer {mixer!r}; expected one of {MIXERS}.")
        self.mixer, self.n_agents, self.embed_dim = mixer, n_agents, embed_dim
        if mixer == "vdn":
            return
        def hypernet(out: int) -> nn.Module:
            return nn.Sequential(nn.Linear(state_dim, hypernet_dim), nn.ReLU(), nn.Linear(hypernet_dim, out))

        self.hyper_w1 = hypernet(n_agents * embed_dim)
        self.hyper_b1 = nn.Linear(state_dim, embed_dim)
        self.hyper_w2 = hypernet(embed_dim)
        self.value = nn.Sequential(nn.Linear(state_dim, embed_dim), nn.ReLU(), nn.Linear(embed_dim, 1))

    def forward(self, agent_qs: th.Tensor, state: th.Tensor) -> th.Tensor:
        """
        :param agent_qs: (n_agents, batch) the agents' utilities, or (k, n_agents, batch): k sets of utilities of
            the same states, mixed with the same weights (computed once from the state)
        :param state: (batch, state_dim)
        :return: Q_tot, (batch,), or (k, batch)
        """
        if self.mixer == "vdn":
            return agent_qs.sum(dim=-2)
        return full_precision(self._mix, agent_qs, state)  # a small network whose output is Q_tot: fp32

    def _mix(self, agent_qs: th.Tensor, state: th.Tensor) -> th.Tensor:
        single = agent_qs.dim() == 2
        qs = agent_qs.unsqueeze(0) if single else agent_qs  # (k, n_agents, batch)
        batch = state.shape[0]
        w1 = self.hyper_w1(state).view(batch, self.n_agents, self.embed_dim)
        w2 = self.hyper_w2(state).view(batch, self.embed_dim, 1)
        if self.mixer == "monotonic":
            w1, w2 = w1.abs(), w2.abs()
        # One set per state: (1 x m) by (m x e) products per sample, which bmm runs slower than a broadcast
        # multiply and sum (docs/benchmarks.md, "MATD3 and FACMAC"); k sets (the simulated utilities) keep bmm, where the
        # broadcast's (batch, k, m, e) tensor would be large.
        product = _per_sample_product if single else th.bmm
        hidden = nn.functional.elu(product(qs.permute(2, 0, 1), w1) + self.hyper_b1(state).unsqueeze(1))  # (batch, k, e)
        q_tot = (product(hidden, w2).squeeze(2) + self.value(state)).t()  # (k, batch)
        return q_tot[0] if single else q_tot


class FactoredCritic(AgentNetwork):
    """
    Per-agent utilities Q_a(o_a, u_a), all agents in one call, and the mixer that combines them.

    :param layout: the agents' sizes
    :param net_arch: hidden layers of the utilities
    :param activation_fn: activation of the utilities
    :param mixer: see :class:`MixingNetwork`
    :param mixing_embed_dim: width of the mixing layer
    :param hypernet_dim: hidden width of the hypernetworks
    :param groups: the agents that share their utility network (None: none do)
    :param agent_id: shared utilities read each agent's one-hot position in its group
    """

    def __init__(
        self,
        layout: AgentLayout,
        net_arch: list[int],
        activation_fn: type[nn.Module],
        mixer: str = "nonmonotonic",
        mixing_embed_dim: int = 32,
        hypernet_dim: int = 64,
        groups: AgentGroups | None = None,
        agent_id: bool = True,
    ):
        super().__init__()
        self.utilities = MultiAgentCritic(layout, "local", net_arch, activation_fn, 1, groups, agent_id)
        self.input_features = self.utilities.input_features  # the utilities' (the mixer computes in fp32)
        self.mixer = MixingNetwork(layout.n_agents, layout.state_dim, mixer, mixing_embed_dim, hypernet_dim)

    def forward(self, obs: th.Tensor, state: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """
        :param obs: (n_agents, batch, obs_dim)
        :param state: (batch, state_dim)
        :param actions: (n_agents, batch, act_dim), each agent's own action
        :return: Q_tot, (batch,)
        """
        return self.mixer(self.utilities(obs, state, actions)[0], state)

    def local(self, obs: th.Tensor, state: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """
        The utilities alone, each agent's of its own observation and action (the staged schedule's first stage).

        :param obs: (n_agents, batch, obs_dim)
        :param state: (batch, state_dim)
        :param actions: (n_agents, batch, act_dim)
        :return: Q_a(o_a, u_a), (n_agents, batch)
        """
        return self.utilities(obs, state, actions)[0]

    def simulated(self, obs: th.Tensor, state: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """
        Each agent's own Q_tot^a = g(s, Q_a(o_1, u_1), ..., Q_a(o_n, u_n)): agent a's critic simulates every
        agent's utility (the paper's Fig. 5), all n * n utilities in one batched call, mixed by the one mixer.

        :param obs: (n_agents, batch, obs_dim)
        :param state: (batch, state_dim)
        :param actions: (n_agents, batch, act_dim) the joint action, the same for every a; or (n_a, n_b, batch,
            act_dim), the joint action that Q_tot^a judges (the actor step lets gradients through a's own entry only)
        :return: Q_tot^a, (n_agents, batch)
        """
        return self.mixer(self.simulated_utilities(obs, state, actions), state)

    def simulated_utilities(self, obs: th.Tensor, state: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """
        The utilities that :meth:`simulated` mixes: agent a's critic of every agent b's observation and action.

        :param obs: (n_agents, batch, obs_dim)
        :param state: (batch, state_dim)
        :param actions: as :meth:`simulated`'s
        :return: Q_a(o_b, u_b), (n_agents a, n_agents b, batch)
        """
        n, batch = obs.shape[:2]
        if actions.dim() == 3:
            actions = actions.unsqueeze(0).expand(n, -1, -1, -1)
        pairs = th.cat([obs.unsqueeze(0).expand(n, -1, -1, -1), actions], dim=3)  # (n_a, n_b, batch, obs + act)
        return self.utilities.local_values(pairs.reshape(n, n * batch, -1)).view(n, n, batch)


class FACMACPolicy(MultiAgentPolicy):
    """
    FACMAC's actors and factored critic.

    :class:`~sb3_marl.common.policies.MultiAgentPolicy` describes the other parameters.

    :param mixer: ``"nonmonotonic"`` (default), ``"monotonic"`` or ``"vdn"``
    :param mixing_embed_dim: width of the mixing layer
    :param hypernet_dim: hidden width of the hypernetworks
    """

    def __init__(
        self,
        *args: Any,
        mixer: str = "nonmonotonic",
        mixing_embed_dim: int = 32,
        hypernet_dim: int = 64,
        **kwargs: Any,
    ):
        mixer_kwargs = {"mixer": mixer, "mixing_embed_dim": mixing_embed_dim, "hypernet_dim": hypernet_dim}
        super().__init__(*args, critic_kwargs=mixer_kwargs, **kwargs)
        if self.critic_input != "local" or self.n_critics != 1:
            raise ValueError(
                f"FACMAC's utilities read each agent's own observation and action, one per agent (critic_input "
                f"'local', n_critics 1); got critic_input={self.critic_input!r}, n_critics={self.n_critics}."
            )

    @property
    def mixer(self) -> str:
        """The mixer's kind (see :class:`MixingNetwork`)."""
        return self.critic_kwargs["mixer"]

    def _make_critic(self, net_arch: list[int]) -> AgentNetwork:
        return FactoredCritic(
            self.layout, net_arch, self.activation_fn, **self.critic_kwargs, groups=self.critic_groups, agent_id=self.agent_id
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(self.critic_kwargs)
        return data


MlpPolicy = FACMACPolicy


# FACMAC with each sequence kind's actors: the kind's policy first, so its hyperparameters and actor come from it
class FACMACLstmPolicy(LstmPolicy, FACMACPolicy):
    """FACMAC with the actors of :class:`~sb3_marl.common.sequence.lstm.LstmPolicy`."""


class FACMACGruPolicy(GruPolicy, FACMACPolicy):
    """FACMAC with the actors of :class:`~sb3_marl.common.sequence.gru.GruPolicy`."""


class FACMACAttentionPolicy(AttentionPolicy, FACMACPolicy):
    """FACMAC with the actors of :class:`~sb3_marl.common.sequence.attention.AttentionPolicy`."""


class FACMACTransformerPolicy(TransformerPolicy, FACMACPolicy):
    """FACMAC with the actors of :class:`~sb3_marl.common.sequence.attention.TransformerPolicy`."""


#: FACMAC's policy per sequence actor kind (a test checks that every registered kind has one)
FACMAC_SEQUENCE_POLICIES: dict[str, type[FACMACPolicy]] = {
    policy.kind: policy for policy in (FACMACLstmPolicy, FACMACGruPolicy, FACMACAttentionPolicy, FACMACTransformerPolicy)
}

#: ``policy=`` by name, as MATD3's (the FACMAC classes behind the same names)
POLICY_ALIASES = {
    "MlpPolicy": FACMACPolicy,
    **{SEQUENCE_POLICIES[kind].__name__: policy for kind, policy in FACMAC_SEQUENCE_POLICIES.items()},
}
