"""MADDPG: centralised critics Q_a(s, u_1..u_n), decentralised deterministic actors (paper eq. 2-3)."""

from typing import ClassVar, TypeVar

import torch as th
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_marl.common.off_policy_algorithm import MultiAgentOffPolicyAlgorithm
from sb3_marl.common.type_aliases import MultiAgentReplayBufferSamples
from sb3_marl.common.utils import soft_update
from sb3_marl.maddpg.policies import AttentionPolicy, LstmPolicy, MlpPolicy, TransformerPolicy

SelfMADDPG = TypeVar("SelfMADDPG", bound="MADDPG")


class MADDPG(MultiAgentOffPolicyAlgorithm):
    """
    Multi-Agent DDPG (Lowe et al., 2017): agent a's critic takes the global state and the joint action,
    Q_a(s, u_1..u_n). In agent a's actor update only a's action comes from its current policy, the others'
    come from the buffer; the TD target uses all agents' target policies. All agents' networks are updated
    in one batched call.

    Subclasses change only the critic input (:attr:`critic_mode`): :class:`~sb3_marl.MADDPG_L` (s, u_a) and
    :class:`~sb3_marl.IDDPG` (o_a, u_a). The parameters are those of
    :class:`~sb3_marl.common.off_policy_algorithm.MultiAgentOffPolicyAlgorithm`; the defaults are the paper's
    (actor lr 1e-3, critic lr 1e-2, gamma 0.95, tau 0.01, buffer 500k, batch 256, epsilon 0.1, noise rate 0.1).
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "LstmPolicy": LstmPolicy,
        "AttentionPolicy": AttentionPolicy,
        "TransformerPolicy": TransformerPolicy,
    }
    critic_mode: ClassVar[str] = "joint"
    # TD3's refinements, off in MADDPG (as SB3's DDPG is TD3 without them); MATD3 turns them on.
    policy_delay: int = 1
    target_policy_noise: float = 0.0
    target_noise_clip: float = 0.0

    def _target_actions(self, next_actor_inputs: tuple[th.Tensor, ...]) -> th.Tensor:
        """The target policies' actions, with TD3's clipped smoothing noise when ``target_policy_noise > 0``."""
        actions = self.actor_target(*next_actor_inputs)
        if self.target_policy_noise > 0:
            noise = (th.randn_like(actions) * self.target_policy_noise).clamp(-self.target_noise_clip, self.target_noise_clip)
            actions = (actions + noise).clamp(-1.0, 1.0) * self.actor.action_mask
        return actions

    def _critic_loss(self, data: MultiAgentReplayBufferSamples) -> tuple[th.Tensor, int]:
        """
        :return: the critics' TD loss, and the number of per-critic losses it sums (for logging their mean)
        """
        with th.no_grad():
            next_actions = self._target_actions(data.next_actor_inputs)
            next_q = self.critic_target(data.next_observations, data.next_states, next_actions)
            next_q = next_q.min(dim=0).values  # (n_agents, batch): the minimum over twin critics
            target_q = data.rewards + (1.0 - data.dones) * self.gamma * next_q
        current_q = self.critic(data.observations, data.states, data.actions)  # (n_critics, n_agents, batch)
        # Sum of the critics' own losses: each one's gradient is that of its own mean squared TD error.
        return (current_q - target_q).pow(2).mean(dim=2).sum(), current_q.shape[0] * current_q.shape[1]

    def _actor_loss(self, data: MultiAgentReplayBufferSamples) -> tuple[th.Tensor, int]:
        """
        :return: the actors' loss (agent a's action from its policy, the others' from the buffer, judged by a's
            first critic), and the number of per-agent losses it sums
        """
        policy_actions = self.actor(*data.actor_inputs)
        q_policy = self.critic(data.observations, data.states, data.actions, policy_actions=policy_actions)[0]
        return -q_policy.mean(dim=1).sum(), q_policy.shape[0]

    def train(self, gradient_steps: int, batch_size: int = 256) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        actor_params, actor_target_params = list(self.actor.parameters()), list(self.actor_target.parameters())
        critic_params, critic_target_params = list(self.critic.parameters()), list(self.critic_target.parameters())
        actor_losses, critic_losses = [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            data = self.replay_buffer.sample(batch_size)

            critic_loss, n_critic_terms = self._critic_loss(data)
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            critic_losses.append(critic_loss.detach() / n_critic_terms)

            if self._n_updates % self.policy_delay == 0:
                actor_loss, n_actor_terms = self._actor_loss(data)
                self.actor.optimizer.zero_grad()
                # Gradients for the actors only: the critics' weight gradients are not needed here.
                actor_loss.backward(inputs=actor_params)
                self.actor.optimizer.step()
                actor_losses.append(actor_loss.detach() / n_actor_terms)
                soft_update(critic_params, critic_target_params, self.tau)
                soft_update(actor_params, actor_target_params, self.tau)

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/critic_loss", th.stack(critic_losses).mean().item())
        if actor_losses:
            self.logger.record("train/actor_loss", th.stack(actor_losses).mean().item())

    def learn(
        self: SelfMADDPG,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "MADDPG",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfMADDPG:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )
