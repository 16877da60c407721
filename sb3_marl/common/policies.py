"""All agents' actors and critics in one policy, batched over agents."""

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

from sb3_marl.common.agent_groups import SHARE_PARAMETERS, AgentGrouping, AgentGroups
from sb3_marl.common.agent_layout import AgentLayout
from sb3_marl.common.distributions import BoxActions, CategoricalActions, make_action_head, sample_gumbel
from sb3_marl.common.torch_layers import AgentCriticInput, AgentMlp
from sb3_marl.common.utils import mode_dependent_modules

#: what a critic reads (see :class:`MultiAgentCritic`)
CRITIC_INPUTS = ("joint", "own", "local")
#: the fewest input features of a critic whose update ``precision="bf16"`` runs in bfloat16: bfloat16 pays for the
#: 9-agent critics' inputs (432 and 477 features) and not for the 3-agent ones (48-69); the widths between are not
#: measured, so they stay fp32. The measurements: docs/benchmarks.md, ``precision="bf16"``.
BF16_MIN_CRITIC_INPUT = 400


class AgentNetwork(nn.Module):
    """
    The base of the actors and critics a :class:`MultiAgentPolicy` holds (all agents' networks in one module),
    declaring the optimizer the policy gives them, as SB3's ``BasePolicy`` declares its own.
    """

    optimizer: th.optim.Optimizer


class AgentActor(AgentNetwork):
    """
    The base of the actors: the last layer's output (``pre_squash``, which subclasses define) through the
    action head (``tanh`` of Box actions, the masked logits of discrete ones).
    """

    action_head: BoxActions | CategoricalActions
    #: the actors' inputs -> the last layer's output, (n_agents, batch, act_width)
    pre_squash: Callable[..., th.Tensor]

    def forward(self, *actor_inputs: th.Tensor) -> th.Tensor:
        return self.action_head(self.pre_squash(*actor_inputs))


class MultiAgentActor(AgentActor):
    """
    The deterministic actors of all agents: ``(n_agents, batch, obs_dim) -> (n_agents, batch, act_dim)`` in
    [-1, 1]; padded action entries (agents with fewer actions than the largest) are always 0. For discrete actions
    the output is the logits, (n_agents, batch, act_width) (see :mod:`sb3_marl.common.distributions`).

    :param layout: the agents' sizes
    :param net_arch: hidden layer sizes
    :param activation_fn: activation function
    :param groups: the agents that share one network (None: none do)
    :param agent_id: shared networks read each agent's one-hot position in its group beside its observation
    :param movement_axes: MPE's movement actions from one signed value per axis
        (:class:`~sb3_marl.common.distributions.MovementAxesActions`)
    """

    def __init__(
        self,
        layout: AgentLayout,
        net_arch: list[int],
        activation_fn: type[nn.Module],
        groups: AgentGroups | None = None,
        agent_id: bool = True,
        movement_axes: bool = False,
    ):
        super().__init__()
        groups = groups or AgentGroups.separate(layout.n_agents)
        self.grouping = AgentGrouping(groups, agent_id=agent_id and groups.shared)
        in_dim = layout.max_obs_dim + self.grouping.id_dim
        self.mlp = AgentMlp(groups.n_groups, in_dim, layout.act_width, net_arch, activation_fn)
        self.action_head = make_action_head(layout, movement_axes)

    def pre_squash(self, obs: th.Tensor) -> th.Tensor:
        """
        :param obs: (n_agents, batch, obs_dim)
        :return: the last layer's output, before the action head (the pre-``tanh`` values, or the unmasked logits),
            (n_agents, batch, act_width)
        """
        grouping = self.grouping
        return grouping.unstack(self.mlp(grouping.stack(grouping.with_id(obs))))


class MultiAgentCritic(AgentNetwork):
    """
    ``n_critics`` Q-functions per agent, all in one call. What they read is ``critic_input``:

    - ``"joint"``: Q_a(s, u_1..u_n) (MADDPG)
    - ``"own"``: Q_a(s, u_a) (MADDPG-L)
    - ``"local"``: Q_a(o_a, u_a) (IDDPG)

    :param layout: the agents' sizes
    :param critic_input: ``"joint"``, ``"own"`` or ``"local"``
    :param net_arch: hidden layer sizes
    :param activation_fn: activation function
    :param n_critics: Q-functions per agent (2 for twin critics)
    :param groups: the agents that share their critics (None: none do); each agent keeps ``n_critics`` of them
    :param agent_id: shared critics read each agent's one-hot position in its group beside their input (with the
        joint input, it is what tells the agents of a group apart)
    """

    _agent_index: th.Tensor
    _critic_index: th.Tensor
    _group_index: th.Tensor

    def __init__(
        self,
        layout: AgentLayout,
        critic_input: str,
        net_arch: list[int],
        activation_fn: type[nn.Module],
        n_critics: int = 1,
        groups: AgentGroups | None = None,
        agent_id: bool = True,
    ):
        super().__init__()
        if critic_input not in CRITIC_INPUTS:
            raise ValueError(f"Unknown critic_input {critic_input!r}; expected one of {CRITIC_INPUTS}.")
        if n_critics < 1:
            raise ValueError(f"n_critics must be at least 1, got {n_critics}.")
        self.critic_input, self.n_critics = critic_input, n_critics
        n, a, s, o = layout.n_agents, layout.act_width, layout.state_dim, layout.max_obs_dim
        # act_width: each agent's action entries as the critics read them (discrete: the one-hot blocks)
        self.n_agents, self.act_width, self.state_dim = n, a, s
        groups = groups or AgentGroups.separate(n)
        self.grouping = AgentGrouping(groups, n_critics, agent_id and groups.shared)
        # The first critic of each agent alone (the actor step's, as TD3's q1_forward): its own stacking indices
        self.first_grouping = AgentGrouping(groups, 1, agent_id and groups.shared) if n_critics > 1 else None
        ids = self.grouping.id_dim
        n_weights = n_critics * groups.n_groups
        shared_dim, own_dim = {"joint": (s + n * a, ids), "own": (s, a + ids), "local": (0, o + a + ids)}[critic_input]
        first_out = net_arch[0] if net_arch else 1
        self.input_layer = AgentCriticInput(n_weights, shared_dim, own_dim, first_out)
        #: the features each Q-function reads
        self.input_features = self.input_layer.in_features
        self.body = AgentMlp(n_weights, first_out, 1, net_arch[1:], activation_fn) if net_arch else None
        self.activation = activation_fn()
        # (critic, agent) -> the agent's row block and its group's column in the joint input's weight
        agent_index = th.arange(n).repeat(n_critics)
        self.register_buffer("_agent_index", agent_index, persistent=False)
        self.register_buffer("_critic_index", th.arange(n_critics).repeat_interleave(n), persistent=False)
        self.register_buffer("_group_index", th.as_tensor(groups.group_of)[agent_index], persistent=False)

    def _own_action_weight(self, n_critics: int) -> th.Tensor:
        """
        (n_critics * n_agents, act_width, out): the rows of the joint input's weight that read each critic's own
        action, for the first ``n_critics`` critics of each agent.
        """
        assert self.input_layer.shared_weight is not None  # the joint input (the only caller) is all shared
        weight = self.input_layer.shared_weight[self.state_dim :]  # (n_agents * act_width, n_weights, out)
        n, out = self.n_agents, weight.shape[-1]
        # Rows of agent a's action, columns of a's critic c (its group's): (n_critics * n_agents, act_width, out)
        weight = weight.view(n, self.act_width, self.n_critics, self.grouping.groups.n_groups, out)
        rows = n_critics * n
        return weight[self._agent_index[:rows], :, self._critic_index[:rows], self._group_index[:rows]]

    @staticmethod
    def _per_critic(x: th.Tensor, n_critics: int) -> th.Tensor:
        """(n_agents, ...) -> (n_critics * n_agents, ...): each agent's input for each of its critics."""
        return x if n_critics == 1 else x.repeat(n_critics, *([1] * (x.dim() - 1)))

    def forward(
        self,
        obs: th.Tensor,
        state: th.Tensor,
        actions: th.Tensor,
        policy_actions: th.Tensor | None = None,
        first_only: bool = False,
    ) -> th.Tensor:
        """
        :param obs: (n_agents, batch, obs_dim)
        :param state: (batch, state_dim)
        :param actions: (n_agents, batch, act_width), the joint action (from the buffer or target policies; discrete
            actions one-hot)
        :param policy_actions: (n_agents, batch, act_width) or None. If given, critic a evaluates agent a's action
            ``policy_actions[a]`` with the other agents' actions from ``actions`` (the MADDPG actor step)
        :param first_only: compute each agent's first critic only (the actor step's, as TD3's ``q1_forward``)
        :return: (n_critics, n_agents, batch), or (1, n_agents, batch) with ``first_only``
        """
        batch = state.shape[0]
        n_critics = 1 if first_only else self.n_critics
        grouping = self.first_grouping if first_only and self.first_grouping is not None else self.grouping
        # the weights of the first critics: the first n_groups of each layer's (critic-major)
        n = grouping.groups.n_groups if n_critics < self.n_critics else None
        if self.critic_input == "joint":
            joint = th.cat([state, actions.transpose(0, 1).reshape(batch, -1)], dim=1)
            # With shared critics, the own part of the input is each agent's one-hot id
            no_features = state.new_zeros(n_critics * self.n_agents, batch, 0)
            ids = grouping.stack(grouping.with_id(no_features)) if grouping.id_dim else None
            hidden = self.input_layer(joint, ids, repeat=grouping.size, n=n)
            if policy_actions is not None:
                # Replace each critic's own entry of the joint action: W (u with u_a -> pi_a) = W u + W_a (pi_a - u_a).
                change = self._per_critic(policy_actions - actions, n_critics)
                if grouping.identity:
                    hidden = th.baddbmm(hidden, change, self._own_action_weight(n_critics))
                else:
                    hidden = hidden + grouping.stack(th.bmm(change, self._own_action_weight(n_critics)))
        else:
            own_actions = actions if policy_actions is None else policy_actions
            if self.critic_input == "own":
                own = grouping.stack(grouping.with_id(self._per_critic(own_actions, n_critics)))
                hidden = self.input_layer(state, own, repeat=grouping.size, n=n)
            else:
                pairs = self._per_critic(th.cat([obs, own_actions], dim=2), n_critics)
                hidden = self.input_layer(None, grouping.stack(grouping.with_id(pairs)), n=n)
        return grouping.unstack(self._rest(hidden, n)).view(n_critics, self.n_agents, batch)

    def _rest(self, hidden: th.Tensor, n: int | None = None) -> th.Tensor:
        """The layers after the first: (groups, batch, first width) -> (groups, batch, 1) (the first ``n`` groups')."""
        return self.body(self.activation(hidden), n) if self.body is not None else hidden

    def local_values(self, inputs: th.Tensor) -> th.Tensor:
        """
        Each critic's value of any observation-action pairs (``critic_input="local"`` only): FACMAC's simulated
        utilities, where agent a's critic judges every agent's observation and action.

        :param inputs: (n_critics * n_agents, batch, obs_dim + act_width), the pairs that each critic reads
        :return: (n_critics * n_agents, batch)
        """
        if self.critic_input != "local":
            raise ValueError(f"local_values reads observation-action pairs: critic_input 'local', not {self.critic_input!r}.")
        grouping = self.grouping
        hidden = self.input_layer(None, grouping.stack(grouping.with_id(inputs)))
        return grouping.unstack(self._rest(hidden)).squeeze(-1)


class MultiAgentPolicy(BasePolicy):
    """
    The actors and critics (and their targets) of all agents, as TD3's policy holds them for one agent.

    Subclasses build other actors or critics by overriding ``_make_actor`` / ``_make_critic``, which read
    their own settings from ``actor_kwargs`` / ``critic_kwargs`` (set by this constructor before it builds them).

    :param observation_space: the VecEnv's (padded) observation space
    :param action_space: the VecEnv's (padded) action space
    :param lr_schedule: actor learning rate schedule
    :param layout: the agents' sizes and action bounds
    :param critic_input: ``"joint"``, ``"own"`` or ``"local"`` (see :class:`MultiAgentCritic`)
    :param critic_lr_schedule: critic learning rate schedule (defaults to ``lr_schedule``)
    :param net_arch: hidden layers, a list for both or ``dict(pi=[...], qf=[...])``
    :param activation_fn: activation function
    :param n_critics: Q-functions per agent
    :param optimizer_class: optimizer class, shared by actors and critics
    :param optimizer_kwargs: extra optimizer arguments (Adam defaults to ``fused=True``)
    :param normalize_images: unused (observations are flat vectors); kept for SB3's policy API
    :param gumbel_temperature: for discrete actions, the temperature of the straight-through Gumbel-softmax through
        which the actors' gradients pass (:meth:`CategoricalActions.straight_through`)
    :param share_parameters: which networks the agents of a group share: ``"none"`` (the paper's setting: every
        agent its own), ``"actors"``, ``"critics"`` or ``"all"``. A group's agents are stacked along the batch
        through its one network (one matrix product per layer, no loop over agents); an agent keeps its own target
        values, losses and (padded) action sizes
    :param agent_groups: ``{group: [agent, ...]}``, every agent once; None: agents are grouped by name, the prefix
        before a last ``_<number>`` (``adversary_0``, ``adversary_1`` -> ``adversary``)
    :param agent_id: shared networks read each agent's one-hot position in its group appended to their input
    :param movement_axes: for MPE's continuous movement actions (``[no-op, left, right, down, up]`` in [0, 1]), the
        actors make them from one signed value per axis, so they never push both ways on one axis
        (:class:`~sb3_marl.common.distributions.MovementAxesActions`); False (the paper's): ``tanh`` on each entry
    :param actor_kwargs: settings of the actor that a subclass builds (e.g. the sequence actors' ``seq_len``)
    :param critic_kwargs: settings of the critic that a subclass builds (e.g. FACMAC's mixer)
    """

    actor: AgentActor
    actor_target: AgentActor
    critic: AgentNetwork
    critic_target: AgentNetwork

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        layout: AgentLayout,
        critic_input: str = "joint",
        critic_lr_schedule: Schedule | None = None,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        n_critics: int = 1,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = False,
        gumbel_temperature: float = 1.0,
        share_parameters: str = "none",
        agent_groups: dict[str, list[str]] | None = None,
        agent_id: bool = True,
        movement_axes: bool = False,
        *,  # set by subclasses, which pass the other arguments on as `*args`
        actor_kwargs: dict[str, Any] | None = None,
        critic_kwargs: dict[str, Any] | None = None,
    ):
        super().__init__(
            observation_space,
            action_space,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            squash_output=True,
            normalize_images=normalize_images,
        )
        if critic_input not in CRITIC_INPUTS:
            raise ValueError(f"Unknown critic_input {critic_input!r}; expected one of {CRITIC_INPUTS}.")
        if not gumbel_temperature > 0:
            raise ValueError(f"gumbel_temperature must be positive, got {gumbel_temperature}.")
        if share_parameters not in SHARE_PARAMETERS:
            raise ValueError(f"share_parameters must be one of {SHARE_PARAMETERS}, got {share_parameters!r}.")
        if net_arch is None:
            net_arch = [64, 64]
        if isinstance(net_arch, dict):
            actor_arch, critic_arch = list(net_arch.get("pi", [64, 64])), list(net_arch.get("qf", [64, 64]))
        else:
            actor_arch, critic_arch = list(net_arch), list(net_arch)
        self.net_arch = net_arch
        self.layout = layout
        self.critic_input = critic_input
        self.gumbel_temperature = gumbel_temperature
        self.share_parameters, self.agent_groups, self.agent_id = share_parameters, agent_groups, agent_id
        self.movement_axes = movement_axes
        groups = AgentGroups.from_agents(layout.agents, agent_groups)
        separate = AgentGroups.separate(layout.n_agents)
        #: the agents that share an actor, and a critic
        self.actor_groups = groups if share_parameters in ("actors", "all") else separate
        self.critic_groups = groups if share_parameters in ("critics", "all") else separate
        self.activation_fn = activation_fn
        self.n_critics = n_critics
        self.actor_kwargs = dict(actor_kwargs or {})
        self.critic_kwargs = dict(critic_kwargs or {})
        low, high = layout.padded_bounds()
        self.register_buffer("action_low", th.as_tensor(low), persistent=False)
        self.register_buffer("action_high", th.as_tensor(high), persistent=False)
        self._np_low, self._np_high = low, high
        #: (n_agents, max_act_dim): 1 on the env's real action entries, 0 on padding (discrete: on real sub-actions)
        self.entry_mask = layout.entry_mask().astype(np.float32)

        self.actor = self._make_actor(actor_arch)
        self.critic = self._make_critic(critic_arch)
        self.actor_target = copy.deepcopy(self.actor)
        self.critic_target = copy.deepcopy(self.critic)
        for target in (self.actor_target, self.critic_target):
            target.requires_grad_(False)
            target.train(False)
        # What set_training_mode switches: the networks' own flags and the modules whose forward reads the mode
        self._mode_modules = [self.actor, self.critic, *mode_dependent_modules(self.actor, self.critic)]
        if self.optimizer_class is th.optim.Adam and not {"fused", "foreach"} & set(self.optimizer_kwargs):
            # The fused kernel is faster than the default per-tensor loop on CPU (docs/benchmarks.md, "What limits it").
            self.optimizer_kwargs = {**self.optimizer_kwargs, "fused": True}
        critic_lr = critic_lr_schedule if critic_lr_schedule is not None else lr_schedule
        # Typed as a factory: `Optimizer`'s own signature is (params, defaults), the concrete optimizers take `lr`.
        make_optimizer: Callable[..., th.optim.Optimizer] = self.optimizer_class
        self.actor.optimizer = make_optimizer(self.actor.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)
        self.critic.optimizer = make_optimizer(self.critic.parameters(), lr=critic_lr(1), **self.optimizer_kwargs)

    def _make_actor(self, net_arch: list[int]) -> AgentActor:
        """The actors (sequence policies build sequence actors from ``actor_kwargs``)."""
        return MultiAgentActor(
            self.layout, net_arch, self.activation_fn, self.actor_groups, self.agent_id, self.movement_axes
        )

    def _make_critic(self, net_arch: list[int]) -> AgentNetwork:
        """The critics (subclasses build others from ``critic_kwargs``, e.g. FACMAC's mixed utilities)."""
        return MultiAgentCritic(
            self.layout, self.critic_input, net_arch, self.activation_fn, self.n_critics, self.critic_groups, self.agent_id
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            {
                # Dummy schedules, as SB3's policies save them: a policy loaded alone is not trained further.
                "lr_schedule": self._dummy_schedule,
                "critic_lr_schedule": self._dummy_schedule,
                "layout": self.layout,
                "critic_input": self.critic_input,
                "net_arch": self.net_arch,
                "activation_fn": self.activation_fn,
                "n_critics": self.n_critics,
                "gumbel_temperature": self.gumbel_temperature,
                "share_parameters": self.share_parameters,
                "agent_groups": self.agent_groups,
                "agent_id": self.agent_id,
                "movement_axes": self.movement_axes,
                "optimizer_class": self.optimizer_class,
                "optimizer_kwargs": self.optimizer_kwargs,
            }
        )
        return data

    def n_parameters(self) -> dict[str, int]:
        """The trained parameters of the actors and of the critics (their targets hold as many again)."""
        networks = {"actor": self.actor, "critic": self.critic}
        return {name: sum(p.numel() for p in net.parameters()) for name, net in networks.items()}

    def set_training_mode(self, mode: bool) -> None:
        """
        Put the policy in training or evaluation mode, as SB3's ``set_training_mode`` (``policy.training`` says
        which). It is called twice per env step (rollout, update), flipping the mode each time, so instead of
        walking every module as ``train(mode)`` does, it switches the modules found at construction whose forward
        reads the mode (:func:`~sb3_marl.common.utils.mode_dependent_modules`: dropout, batch norm, a user's own
        modules), and the actor's and critic's own flags. The target networks stay in evaluation mode.

        :param mode: True for training mode, False for evaluation mode
        """
        self.training = mode
        if mode != self.actor.training:
            for module in self._mode_modules:
                module.training = mode

    def bf16_gains(self) -> frozenset[str]:
        """
        The networks whose update runs faster with bfloat16 products on hardware that has them (what
        ``precision="bf16"`` autocasts): the critics with at least :data:`BF16_MIN_CRITIC_INPUT` input features.
        The MLP actors' products are too small to gain: the casts cost more than they save.
        """
        features: int = getattr(self.critic, "input_features")  # noqa: B009 (MultiAgentCritic's and FactoredCritic's)
        return frozenset({"critic"}) if features >= BF16_MIN_CRITIC_INPUT else frozenset()

    def forward(self, obs: th.Tensor, deterministic: bool = True) -> th.Tensor:
        return self._predict(obs, deterministic)

    def _predict(self, observation: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        """
        :param observation: (n_agents, batch, obs_dim)
        :param deterministic: for discrete actions, the argmax rather than a sample (Box actions are deterministic)
        :return: scaled actions in [-1, 1], (n_agents, batch, act_dim); discrete ones one-hot (n_agents, batch,
            act_width)
        """
        return self._as_actions(self.actor(observation), deterministic)

    @property
    def action_head(self) -> BoxActions | CategoricalActions:
        """The actors' output layer (it holds no parameters: the target actors' is the same)."""
        return self.actor.action_head

    @property
    def categorical(self) -> CategoricalActions:
        """The actors' discrete output layer (discrete actions only)."""
        head = self.action_head
        if not isinstance(head, CategoricalActions):
            raise TypeError(f"The actions are continuous: {self.layout.describe()}.")
        return head

    def _as_actions(self, outputs: th.Tensor, deterministic: bool) -> th.Tensor:
        """The actors' outputs as actions: Box actions as they are, discrete ones one-hot (argmax or a sample)."""
        if not self.layout.discrete:
            return outputs
        return self.categorical.greedy(outputs) if deterministic else self.categorical.sample(outputs)

    def train_actions(self, *actor_inputs: th.Tensor) -> th.Tensor:
        """
        The current actors' actions as the critics read them, for the actors' loss: Box actions, or discrete ones
        as straight-through Gumbel-softmax samples (one-hot forward, the relaxed sample's gradient backward).

        :param actor_inputs: what the actors read (the samples' ``actor_inputs``)
        :return: (n_agents, batch, act_width)
        """
        return self._train_squash(self.actor(*actor_inputs))

    def train_actions_and_pre_squash(self, *actor_inputs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """
        :meth:`train_actions`, and the actors' outputs before their action head (for
        :meth:`pre_squash_penalty`).

        :param actor_inputs: what the actors read
        :return: the actions (n_agents, batch, act_width), and the pre-squash outputs, same shape
        """
        pre_squash = self.actor.pre_squash(*actor_inputs)
        return self._train_squash(self.action_head(pre_squash)), pre_squash

    def _train_squash(self, outputs: th.Tensor) -> th.Tensor:
        if not self.layout.discrete:
            return outputs
        return self.categorical.straight_through(outputs, self.gumbel_temperature)

    def pre_squash_penalty(self, pre_squash: th.Tensor, coef: float = 1.0) -> th.Tensor:
        """
        The actor-output penalty of openai/maddpg (``action_reg_coef``): ``coef`` times each agent's mean squared
        pre-squash output (the pre-``tanh`` values of Box actions, the logits of discrete ones) over the batch and
        its real entries, summed over the agents (so each agent's gradient is its own mean's).

        :param pre_squash: (n_agents, batch, act_width)
        :param coef: the coefficient
        :return: the penalty, a scalar
        """
        mask = self.action_head.width_mask  # (n_agents, 1, act_width): 1 on real entries (choices)
        # each real entry's weight in its agent's mean over the batch: one product and one sum for all agents
        weight = mask / mask.sum(dim=(1, 2), keepdim=True)
        return (pre_squash.square() * weight).sum() * (coef / pre_squash.shape[1])

    # --- numpy boundary ----------------------------------------------------------------------------------
    def advance_state(
        self, observation: np.ndarray, state: tuple[np.ndarray, ...] | None, episode_start: np.ndarray | None
    ) -> tuple[np.ndarray, ...] | None:
        """
        The policy state after seeing ``observation`` (MLP policies have none; sequence policies roll their window).

        :param observation: (n_copies, n_agents, obs_dim)
        :param state: the previous state
        :param episode_start: where an episode starts
        :return: the new state
        """
        return None

    def _actor_inputs(self, observation: np.ndarray, state: tuple[np.ndarray, ...] | None) -> tuple[th.Tensor, ...]:
        """The actor's inputs for (n_copies, n_agents, obs_dim) observations and the (advanced) state."""
        return (th.as_tensor(observation, dtype=th.float32, device=self.device).transpose(0, 1),)

    def actor_outputs(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """
        The actors' outputs for VecEnv observations: actions in [-1, 1], or the logits of discrete actions.

        :param observation: (n_copies * n_agents, obs_dim) or (n_copies, n_agents, obs_dim)
        :param state: the policy state (sequence policies: the rolling windows), None at the start
        :param episode_start: (n_copies * n_agents,) or (n_copies,): where an episode starts (resets the state)
        :return: actions (n_copies, n_agents, act_dim) or logits (n_copies, n_agents, act_width), and the new state
        """
        obs = np.asarray(observation, dtype=np.float32).reshape(-1, self.layout.n_agents, self.layout.max_obs_dim)
        state = self.advance_state(obs, state, episode_start)
        with th.no_grad():
            actions = self.actor(*self._actor_inputs(obs, state))  # (n_agents, n_copies, act_dim)
        return actions.transpose(0, 1).cpu().numpy(), state

    def unscale_action(self, scaled_action: np.ndarray) -> np.ndarray:
        """
        Map actions from [-1, 1] to each agent's own bounds; discrete choices (0-based) to the env's actions
        (gymnasium's ``start`` added).

        :param scaled_action: (..., n_agents, act_dim)
        :return: actions in the env's units, same shape (discrete: int64)
        """
        if self.layout.discrete:
            return (scaled_action + self._np_low).astype(np.int64) * self.entry_mask.astype(np.int64)
        return self._np_low + 0.5 * (scaled_action + 1.0) * (self._np_high - self._np_low)

    def scale_action(self, action: np.ndarray) -> np.ndarray:
        """
        Map actions from each agent's own bounds to [-1, 1]; discrete actions to 0-based choices.

        :param action: (..., n_agents, act_dim)
        :return: scaled actions, same shape
        """
        if self.layout.discrete:
            return ((action - self._np_low) * self.entry_mask).astype(np.int64)
        return 2.0 * (action - self._np_low) / (self._np_high - self._np_low) - 1.0

    def choices(self, logits: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """
        The discrete choices of the actors' logits.

        :param logits: (n_copies, n_agents, act_width)
        :param deterministic: the argmax, or a sample of each categorical (from torch's generator)
        :return: (n_copies, n_agents, max_act_dim) 0-based choices
        """
        logits_t = th.as_tensor(logits, device=self.device).transpose(0, 1)
        noise = None if deterministic else sample_gumbel(logits_t.shape, logits_t)
        return self.categorical.index(logits_t, noise).transpose(0, 1).cpu().numpy()

    # (ignore: for a dict observation the actions are a dict, where SB3's predict returns an array)
    def predict(  # type: ignore[override]
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray | dict[str, np.ndarray], tuple[np.ndarray, ...] | None]:
        """
        Actions of all agents. Box actions are deterministic (``deterministic`` changes nothing; the exploration
        noise is the algorithm's, during training); discrete ones are the argmax of the actors' logits with
        ``deterministic=True``, else a sample of their categoricals.

        :param observation: the VecEnv's observations, (n_copies * n_agents, obs_dim), or one copy's
            ``{agent: obs}`` dict as a PettingZoo ``ParallelEnv`` returns it
        :param state: the policy state: None for MLP policies; for sequence policies the rolling window of each
            env copy and agent (None at the start)
        :param episode_start: where an episode starts, per slot or per copy (resets the window there)
        :param deterministic: for discrete actions, the argmax rather than a sample
        :return: actions in the env's units, shaped like the observations (a dict for a dict), and the state.
            Discrete actions are ints: (n_copies * n_agents,) where every agent's space is ``Discrete``, else
            (n_copies * n_agents, max_act_dim)
        """
        self.set_training_mode(False)
        lay = self.layout
        if isinstance(observation, dict):
            missing = [agent for agent in lay.agents if agent not in observation]
            if missing:
                raise ValueError(f"The observation dict lacks agents {missing}; it needs one entry per agent {lay.agents}.")
            padded = np.zeros((1, lay.n_agents, lay.max_obs_dim), dtype=np.float32)
            for a, (agent, dim) in enumerate(zip(lay.agents, lay.obs_dims, strict=True)):
                value = np.asarray(observation[agent], dtype=np.float32).ravel()
                if value.shape[0] != dim:
                    raise ValueError(
                        f"The observation of agent {agent!r} has {value.shape[0]} entries; its observation space has "
                        f"{dim}. Pass the observations the env returns."
                    )
                padded[0, a, :dim] = value
            actions, state = self._env_actions(padded, state, episode_start, deterministic)
            return {agent: lay.env_action(a, actions[0, a]) for a, agent in enumerate(lay.agents)}, state
        obs = np.asarray(observation)
        if obs.shape[-1] != lay.max_obs_dim or obs.size % (lay.n_agents * lay.max_obs_dim) != 0:
            raise ValueError(
                f"Observation of shape {obs.shape} does not fit {lay.n_agents} agents with observations of size "
                f"{lay.max_obs_dim}: pass the VecEnv's observations, shaped (n_copies * n_agents, obs_dim)."
            )
        actions, state = self._env_actions(obs, state, episode_start, deterministic)
        if not lay.discrete:
            return actions.reshape(-1, lay.max_act_dim).astype(np.float32), state
        return (actions.reshape(-1) if all(lay.act_scalar) else actions.reshape(-1, lay.max_act_dim)), state

    def _env_actions(
        self,
        observation: np.ndarray,
        state: tuple[np.ndarray, ...] | None,
        episode_start: np.ndarray | None,
        deterministic: bool,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """The actions in the env's units, (n_copies, n_agents, max_act_dim), and the new state."""
        outputs, state = self.actor_outputs(observation, state, episode_start)
        scaled = self.choices(outputs, deterministic) if self.layout.discrete else outputs
        return self.unscale_action(scaled), state
