"""MATD3: the family's general algorithm. MADDPG, MADDPG-L, IDDPG and FACMAC are special cases of it."""

import math
from typing import Any, ClassVar, TypeVar

import torch as th
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import get_parameters_by_name, polyak_update

from sb3_marl.common.buffers import MultiAgentReplayBuffer
from sb3_marl.common.distributions import BoxActions
from sb3_marl.common.off_policy_algorithm import MultiAgentOffPolicyAlgorithm
from sb3_marl.common.policies import CRITIC_INPUTS
from sb3_marl.common.type_aliases import MultiAgentReplayBufferSamples
from sb3_marl.common.utils import AgentGradClipper, soft_update
from sb3_marl.matd3.policies import POLICY_ALIASES

SelfMATD3 = TypeVar("SelfMATD3", bound="MATD3")


class MATD3(MultiAgentOffPolicyAlgorithm):
    """
    Multi-agent TD3 (Ackermann et al., 2019): ``n_critics`` critics per agent with the minimum of their targets in
    the TD target, clipped Gaussian noise on the target policies' actions, and the actors (and all target networks)
    updated once every ``policy_delay`` critic updates. In agent a's actor update only a's action comes from its
    current policy, the others' come from the buffer, judged by a's first critic alone (TD3's ``q1_forward``: the
    other critics are not evaluated). All agents' networks are updated in one batched call.

    This is the family's general algorithm, as SB3's TD3 is DDPG's: MADDPG is MATD3 with one critic, no target
    smoothing and no delay; MADDPG-L and IDDPG change the critic input as well; FACMAC changes the losses.

    :param policy: the policy model to use ("MlpPolicy", "LstmPolicy", "GruPolicy", "AttentionPolicy",
        "TransformerPolicy": ``POLICY_ALIASES``)
    :param env: the env to learn from: a PettingZoo ``ParallelEnv``, a factory of one, a SuperSuit vec env of one,
        a :class:`~sb3_marl.common.vec_env.MultiAgentVecEnv`, or a registered name (``"spread-6a"``,
        ``"simple_spread_v4"``, ...); None when loading
    :param learning_rate: actor learning rate, a float or a schedule of the progress remaining (1 to 0)
    :param critic_learning_rate: critic learning rate, a float or a schedule
    :param buffer_size: size of the replay buffer, in joint transitions
    :param learning_starts: how many env steps of uniformly random actions to collect before learning starts
    :param batch_size: minibatch size of each gradient update
    :param tau: the soft update coefficient ("Polyak update", between 0 and 1)
    :param gamma: the discount factor
    :param n_steps: the length of the n-step returns the critics learn from (1: one-step TD, the paper's); SB3's
        ``n_steps``: the replay buffer sums up to ``n_steps`` discounted rewards of an episode and bootstraps from
        the last step's next observation (also ``replay_buffer_kwargs=dict(n_steps=..., gamma=...)``)
    :param train_freq: update the model every ``train_freq`` steps (of all env copies), or ``(n, "episode")``
    :param gradient_steps: gradient steps after each rollout (-1: as many as env steps collected)
    :param epsilon: probability that an agent takes a uniformly random action instead of its policy's (per agent
        and step, after ``learning_starts``): a float or a schedule of the progress remaining (see
        :func:`~sb3_marl.common.exploration.exploration_decay`)
    :param noise_rate: standard deviation of the Gaussian noise added to the policy's actions, in units of half
        the action range (the paper's code base: ``noise_rate * high_action`` for actions in [-high, high]): a float
        or a schedule
    :param action_noise: an SB3 ``ActionNoise`` added on top, in the scaled action space (one value per slot)
    :param replay_buffer_class: replay buffer class (a :class:`~sb3_marl.common.buffers.MultiAgentReplayBuffer`
        subclass)
    :param replay_buffer_kwargs: keyword arguments for the replay buffer
    :param critic_input: what each agent's critics read: ``"joint"`` (MADDPG's Q_a(s, u_1..u_n)), ``"own"``
        (MADDPG-L's Q_a(s, u_a)) or ``"local"`` (IDDPG's Q_a(o_a, u_a))
    :param n_critics: Q-functions per agent (the TD target takes their minimum)
    :param policy_delay: critic updates per actor (and target) update
    :param target_policy_noise: standard deviation of the target smoothing noise, in the scaled action space [-1, 1]
        (discrete actions: the scale of Gumbel noise on the target logits)
    :param target_noise_clip: the smoothing noise is clipped to [-clip, clip], for Box and discrete actions alike
        (0: no smoothing noise; ``math.inf``: no clip)
    :param policy_kwargs: extra arguments of the policy (``net_arch``, ``activation_fn``, ...)
    :param stats_window_size: number of episodes that the rollout statistics average over
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param verbose: 0 no output, 1 info, 2 debug
    :param device: PyTorch device
    :param seed: seed of the pseudo random generators (and of the env copies, ``seed + copy``)
    :param seq_len: window length of sequence policies (default 5); not used by "MlpPolicy"
    :param precision: ``"fp32"``, ``"bf16"`` (the update's matrix products in bfloat16 in the networks where that
        pays on this hardware) or a dict per network, ``{"actor": "bf16", "critic": "fp32"}``; see
        :class:`~sb3_marl.common.off_policy_algorithm.MultiAgentOffPolicyAlgorithm`
    :param max_grad_norm: clip each agent's critic gradients, and each agent's actor gradients, to this norm
        (:class:`~sb3_marl.common.utils.AgentGradClipper`: per critic of an agent, per group under parameter
        sharing; FACMAC's mixer as one more unit); None: no clipping (the paper's setting). The reference code bases
        clip at 0.5 (github.com/openai/maddpg, per variable; github.com/oxwhirl/facmac, per network). It bounds the
        steps of a critic trained at a high learning rate (the paper's 1e-2); on spread-6a at the paper's settings
        it avoids MADDPG's early collapse but not the actions' saturation (docs/benchmarks.md, "Stability")
    :param action_reg_coef: the actor loss adds this coefficient times each agent's mean squared pre-squash output
        (the pre-``tanh`` values of Box actions, the logits of discrete ones;
        :meth:`~sb3_marl.common.policies.MultiAgentPolicy.pre_squash_penalty`); 0: none (the paper's setting).
        github.com/openai/maddpg uses 1e-3. It keeps the actors off the flat ends of ``tanh``, where they saturate
        (``train/action_saturation``) and their gradient vanishes; on spread-6a at the paper's settings 1e-3 cuts
        the saturation from about 90% to 67% (docs/benchmarks.md, "Stability")
    :param _init_setup_model: whether to build the networks at creation
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = POLICY_ALIASES  # type: ignore[assignment]

    def __init__(
        self,
        policy: str | type[BasePolicy],
        env: GymEnv | Any,
        learning_rate: float | Schedule = 1e-3,
        critic_learning_rate: float | Schedule = 1e-2,
        buffer_size: int = 500_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.01,
        gamma: float = 0.95,
        n_steps: int = 1,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        epsilon: float | Schedule = 0.1,
        noise_rate: float | Schedule = 0.1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[MultiAgentReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        critic_input: str = "joint",
        n_critics: int = 2,
        policy_delay: int = 2,
        target_policy_noise: float = 0.2,
        target_noise_clip: float = 0.5,
        policy_kwargs: dict[str, Any] | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        verbose: int = 0,
        device: th.device | str = "auto",
        seed: int | None = None,
        seq_len: int | None = None,
        precision: str | dict[str, str] = "fp32",
        max_grad_norm: float | None = None,
        action_reg_coef: float = 0.0,
        _init_setup_model: bool = True,
    ):
        if critic_input not in CRITIC_INPUTS:
            raise ValueError(f"critic_input must be one of {CRITIC_INPUTS}, got {critic_input!r}.")
        if n_critics < 1:
            raise ValueError(f"n_critics must be at least 1, got {n_critics}.")
        if policy_delay < 1:
            raise ValueError(f"policy_delay must be at least 1, got {policy_delay}.")
        if target_policy_noise < 0 or target_noise_clip < 0:
            raise ValueError(
                f"target_policy_noise ({target_policy_noise}) and target_noise_clip ({target_noise_clip}) must be >= 0."
            )
        if max_grad_norm is not None and not max_grad_norm > 0:
            raise ValueError(f"max_grad_norm is a gradient norm: positive, or None for no clipping; got {max_grad_norm}.")
        if not action_reg_coef >= 0:
            raise ValueError(f"action_reg_coef is a penalty's coefficient: >= 0, got {action_reg_coef}.")
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            critic_learning_rate=critic_learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            n_steps=n_steps,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            epsilon=epsilon,
            noise_rate=noise_rate,
            action_noise=action_noise,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            seq_len=seq_len,
            precision=precision,
            _init_setup_model=False,
        )
        self.critic_input = critic_input
        self.n_critics = n_critics
        self.policy_delay = policy_delay
        self.target_policy_noise = target_policy_noise
        self.target_noise_clip = target_noise_clip
        self.max_grad_norm = max_grad_norm
        self.action_reg_coef = action_reg_coef
        if _init_setup_model:
            self._setup_model()

    def _policy_arguments(self) -> dict[str, Any]:
        return {"critic_input": self.critic_input, "n_critics": self.n_critics}

    def _setup_model(self) -> None:
        super()._setup_model()
        # the detached values of the last update that the diagnostics read (see _record_diagnostics)
        self._update_values: dict[str, th.Tensor] = {}
        clip = self.max_grad_norm
        networks = {"actor": self.actor, "critic": self.critic}
        self._grad_clippers = {} if clip is None else {name: AgentGradClipper(net, clip) for name, net in networks.items()}
        # Batch norm's running statistics (a user's layers: none of ours has them) are copied to the targets, as TD3
        # does, so that the targets in evaluation mode normalise with the statistics of the data; only the networks
        # that have them are listed, so the default update loops over nothing
        pairs = ((self.actor, self.actor_target), (self.critic, self.critic_target))
        stats = [tuple(get_parameters_by_name(module, ["running_"]) for module in pair) for pair in pairs]
        self._running_stats = [(online, target) for online, target in stats if online]

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_update_values", "_grad_clippers", "_running_stats"]

    def _target_actions(self, next_actor_inputs: tuple[th.Tensor, ...]) -> th.Tensor:
        """
        The target policies' actions, with TD3's clipped smoothing noise when ``target_policy_noise > 0``. Discrete
        actions are the one-hot argmax of the target logits; their smoothing puts the noise on the logits: Gumbel
        noise times ``target_policy_noise``, clipped to ``target_noise_clip`` (Gumbel noise unscaled and unclipped
        would sample the target policy's categorical).
        """
        with self._autocast("actor"):
            outputs = self.actor_target(*next_actor_inputs)
        if self.policy.layout.discrete:
            return self.policy.categorical.greedy(outputs, self.target_policy_noise, self.target_noise_clip)
        if self.target_policy_noise > 0:
            noise = (th.randn_like(outputs) * self.target_policy_noise).clamp(-self.target_noise_clip, self.target_noise_clip)
            outputs = (outputs + noise).clamp(-1.0, 1.0) * self.policy.action_head.width_mask
        return outputs

    def _critic_loss(self, data: MultiAgentReplayBufferSamples) -> tuple[th.Tensor, int]:
        """
        :return: the critics' TD loss, and the number of per-critic losses it sums (for logging their mean)
        """
        with th.no_grad():
            next_actions = self._target_actions(data.next_actor_inputs)
            next_q = self.critic_target(data.next_observations, data.next_states, next_actions)
            next_q = next_q.min(dim=0).values  # (n_agents, batch): the minimum over twin critics
            discounts = self.gamma if data.discounts is None else data.discounts  # n-step returns: gamma ** k
            target_q = data.rewards + (1.0 - data.dones) * discounts * next_q
        current_q = self.critic(data.observations, data.states, data.actions)  # (n_critics, n_agents, batch)
        self._update_values["q"] = current_q.detach()
        # Sum of the critics' own losses: each one's gradient is that of its own mean squared TD error.
        return (current_q - target_q).pow(2).mean(dim=2).sum(), current_q.shape[0] * current_q.shape[1]

    def _actor_loss(self, data: MultiAgentReplayBufferSamples) -> tuple[th.Tensor, int]:
        """
        :return: the actors' loss (agent a's action from its policy, the others' from the buffer, judged by a's
            first critic), and the number of per-agent losses it sums
        """
        policy_actions, penalty = self._policy_actions(data)
        q_policy = self.critic(data.observations, data.states, data.actions, policy_actions=policy_actions, first_only=True)[0]
        return self._with_penalty(-q_policy.mean(dim=1).sum(), penalty), q_policy.shape[0]

    def _policy_actions(self, data: MultiAgentReplayBufferSamples) -> tuple[th.Tensor, th.Tensor | None]:
        """
        :return: every agent's action from its current policy, as the critics read them (the actor losses'), and
            the actor-output penalty, summed over the agents (None when ``action_reg_coef`` is 0)
        """
        penalty = None
        with self._autocast("actor"):
            if self.action_reg_coef == 0:
                actions = self.policy.train_actions(*data.actor_inputs)
            else:
                actions, pre_squash = self.policy.train_actions_and_pre_squash(*data.actor_inputs)
        if self.action_reg_coef != 0:
            penalty = self.policy.pre_squash_penalty(pre_squash, self.action_reg_coef)
            self._update_values["action_reg_loss"] = penalty.detach()
        self._update_values["policy_actions"] = actions.detach()
        return actions, penalty

    @staticmethod
    def _with_penalty(loss: th.Tensor, penalty: th.Tensor | None) -> th.Tensor:
        return loss if penalty is None else loss + penalty

    def _record_diagnostics(self) -> None:
        """
        Log the diagnostics of the last update (the actors' of the last actor update; one device sync):

        - ``train/q_mean`` and ``train/q_abs_max``: the critics' values of the batch (FACMAC: Q_tot), far above what
          the rewards allow when a critic diverges;
        - ``train/action_saturation`` (Box actions): the share of the current policies' action entries on the batch
          within 5% of the half-range of their bound (``|a| >= 0.95`` scaled), near 1 when the actors saturate
          (with ``movement_axes``, of the two axes: :meth:`~sb3_marl.common.distributions.BoxActions.saturation`);
        - ``train/utility_std`` (FACMAC): the utilities' standard deviation across the batch, averaged over the
          agents, near 0 when they no longer tell states apart (and so give the actors no gradient);
        - with the options on, ``train/action_reg_loss`` and the mean per-agent gradient norms before clipping,
          ``train/actor_grad_norm`` and ``train/critic_grad_norm``.
        """
        values, stats = self._update_values, {}
        if "q" in values:
            stats["q_mean"], stats["q_abs_max"] = values["q"].mean(), values["q"].abs().amax()
        if "policy_actions" in values and not self.policy.layout.discrete:
            head = self.policy.action_head
            assert isinstance(head, BoxActions)
            stats["action_saturation"] = head.saturation(values["policy_actions"])
        if "utilities" in values:
            stats["utility_std"] = values["utilities"].std(dim=-1).mean()
        for name in ("action_reg_loss", "actor_grad_norm", "critic_grad_norm"):
            if name in values:
                stats[name] = values[name].mean()
        if stats:
            for name, value in zip(stats, th.stack([v.float() for v in stats.values()]).tolist(), strict=True):
                self.logger.record(f"train/{name}", value)

    def _clip_gradients(self, network: str) -> None:
        """Clip the ``"actor"``'s or the ``"critic"``'s gradients per agent, if ``max_grad_norm`` is set."""
        if network in self._grad_clippers:
            self._update_values[f"{network}_grad_norm"] = self._grad_clippers[network]()

    def _non_finite_loss(self, name: str, value: float, update: int) -> FloatingPointError:
        return FloatingPointError(
            f"The {name} loss is {value} at update {update} (env step {self.num_timesteps}): training stopped before "
            "this update changed any parameter, so the model and its last checkpoint are intact. A diverging critic "
            "usually needs a lower critic_learning_rate, or rewards of a smaller scale."
        )

    def _check_loss(self, name: str, loss: th.Tensor, skip: th.Tensor | None) -> None:
        """
        Keep a non-finite loss from changing the parameters. With ``skip`` (the optimizers skip their step where it is
        non-zero; on an accelerator, with fused optimizers), on the device: the flag is raised, so this step and
        every later one of the ``train`` call leave the parameters, the optimizers' states and the targets as they
        were, and ``train`` raises at its end, where it reads the losses anyway; no device sync per step. Without
        (on the CPU, or an optimizer that cannot skip a step), the error is raised here.
        """
        if skip is not None:
            th.maximum(skip, (~th.isfinite(loss)).to(skip.dtype), out=skip)
        elif not th.isfinite(loss):
            raise self._non_finite_loss(name, loss.item(), self._n_updates)

    def _reading_a_loss_syncs(self) -> bool:
        """
        Whether reading a loss waits for the device (an accelerator's): where it does not (the CPU), the loss is
        checked at each step, which costs less there than skipping on the device (the update at N=3 took 7% longer
        with the skip, docs/benchmarks.md).
        """
        return self.device.type != "cpu"

    def _step_skip_flag(self) -> th.Tensor | None:
        """
        The flag by which both optimizers skip their steps on the device (``found_inf``, as AMP's GradScaler sets
        it; PyTorch's fused optimizers, e.g. the default fused Adam, read it), or None where either cannot, or where
        a loss is read without a device sync.
        """
        optimizers = (self.actor.optimizer, self.critic.optimizer)
        if not self._reading_a_loss_syncs():
            return None
        if not all(getattr(optimizer, "_step_supports_amp_scaling", False) for optimizer in optimizers):
            return None
        skip = th.zeros((), device=self.device)
        for optimizer in optimizers:
            optimizer.found_inf = skip  # type: ignore[attr-defined]
        return skip

    def train(self, gradient_steps: int, batch_size: int = 256) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        self._record_exploration()
        actor_params, actor_target_params = list(self.actor.parameters()), list(self.actor_target.parameters())
        critic_params, critic_target_params = list(self.critic.parameters()), list(self.critic_target.parameters())
        actor_losses, critic_losses = [], []
        #: (network, update) of each loss, in the order they were computed
        computed: list[tuple[str, int]] = []
        skip = self._step_skip_flag()
        try:
            for _ in range(gradient_steps):
                self._n_updates += 1
                data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)

                # The critics' context; the actors' forward passes inside set their own (`_target_actions`)
                with self._autocast("critic"):
                    critic_loss, n_critic_terms = self._critic_loss(data)
                self._check_loss("critic", critic_loss, skip)
                self.critic.optimizer.zero_grad()
                critic_loss.backward()
                self._clip_gradients("critic")
                self.critic.optimizer.step()
                critic_losses.append(critic_loss.detach() / n_critic_terms)
                computed.append(("critic", self._n_updates))

                if self._n_updates % self.policy_delay == 0:
                    with self._autocast("critic"):  # and the actors' inside, in `_policy_actions`
                        actor_loss, n_actor_terms = self._actor_loss(data)
                    self._check_loss("actor", actor_loss, skip)
                    self.actor.optimizer.zero_grad()
                    # Gradients for the actors only: the critics' weight gradients are not needed here.
                    actor_loss.backward(inputs=actor_params)
                    self._clip_gradients("actor")
                    self.actor.optimizer.step()
                    actor_losses.append(actor_loss.detach() / n_actor_terms)
                    computed.append(("actor", self._n_updates))
                    tau = self.tau if skip is None else (1.0 - skip) * self.tau  # skipped steps: the targets stay
                    soft_update(critic_params, critic_target_params, tau)
                    soft_update(actor_params, actor_target_params, tau)
                    for stats, target_stats in self._running_stats:
                        polyak_update(stats, target_stats, 1.0)
        finally:
            for optimizer in (self.actor.optimizer, self.critic.optimizer):
                optimizer.__dict__.pop("found_inf", None)

        # One read of the losses: their means to log, and whether one of them was not finite
        means = th.stack([th.stack(losses).mean() for losses in (critic_losses, actor_losses) if losses]).tolist()
        if not all(math.isfinite(mean) for mean in means):  # the first non-finite loss, and its update
            values = {name: iter(th.stack(losses).tolist() if losses else []) for name, losses in
                      (("critic", critic_losses), ("actor", actor_losses))}
            for name, update in computed:
                value = next(values[name])
                if not math.isfinite(value):
                    raise self._non_finite_loss(name, value, update)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/critic_loss", means[0])
        if actor_losses:
            self.logger.record("train/actor_loss", means[1])
        self._record_diagnostics()

    def learn(
        self: SelfMATD3,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "MATD3",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfMATD3:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
