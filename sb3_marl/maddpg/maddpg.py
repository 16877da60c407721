"""MADDPG: centralised critics Q_a(s, u_1..u_n), decentralised deterministic actors (paper eq. 2-3)."""

from typing import ClassVar, TypeVar

import torch as th
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_marl.common.off_policy_algorithm import MultiAgentOffPolicyAlgorithm
from sb3_marl.common.utils import soft_update
from sb3_marl.maddpg.policies import MlpPolicy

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

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MlpPolicy}
    critic_mode: ClassVar[str] = "joint"

    def train(self, gradient_steps: int, batch_size: int = 256) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        actor_params, actor_target_params = list(self.actor.parameters()), list(self.actor_target.parameters())
        critic_params, critic_target_params = list(self.critic.parameters()), list(self.critic_target.parameters())
        actor_losses, critic_losses = [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            data = self.replay_buffer.sample(batch_size)

            with th.no_grad():
                next_actions = self.actor_target(data.next_observations)
                next_q = self.critic_target(data.next_observations, data.next_states, next_actions)
                next_q = next_q.min(dim=0).values  # (n_agents, batch); a single critic: itself
                target_q = data.rewards + (1.0 - data.dones) * self.gamma * next_q

            current_q = self.critic(data.observations, data.states, data.actions)  # (n_critics, n_agents, batch)
            # Sum of the agents' own losses: each agent's gradient is that of its own mean squared TD error.
            critic_loss = (current_q - target_q).pow(2).mean(dim=2).sum()
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            critic_losses.append(critic_loss.detach())

            policy_actions = self.actor(data.observations)
            q_policy = self.critic(data.observations, data.states, data.actions, policy_actions=policy_actions)[0]
            actor_loss = -q_policy.mean(dim=1).sum()
            self.actor.optimizer.zero_grad()
            # Gradients for the actors only: the critics' weight gradients are not needed here.
            actor_loss.backward(inputs=actor_params)
            self.actor.optimizer.step()
            actor_losses.append(actor_loss.detach())

            soft_update(critic_params, critic_target_params, self.tau)
            soft_update(actor_params, actor_target_params, self.tau)

        n_losses = self.agent_layout.n_agents
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/actor_loss", (th.stack(actor_losses).mean() / n_losses).item())
        self.logger.record("train/critic_loss", (th.stack(critic_losses).mean() / (n_losses * self.n_critics)).item())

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
