"""FACMAC: factored multi-agent centralised policy gradients (Peng et al., 2021; paper eq. 7-9)."""

from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_marl.common.buffers import MultiAgentReplayBuffer
from sb3_marl.common.type_aliases import MultiAgentReplayBufferSamples
from sb3_marl.common.vec_env import MultiAgentVecEnv
from sb3_marl.facmac.policies import (
    FACMACAttentionPolicy,
    FACMACLstmPolicy,
    FACMACPolicy,
    FACMACTransformerPolicy,
    MlpPolicy,
)
from sb3_marl.maddpg.maddpg import MADDPG

SelfFACMAC = TypeVar("SelfFACMAC", bound="FACMAC")


def _individual_reward_error(what: str) -> ValueError:
    return ValueError(
        f"FACMAC learns one Q_tot from a reward shared by the team, but {what}. Use an env with a team reward "
        "(for mpe2 spread: `local_ratio=0`), or an algorithm with per-agent critics (MADDPG, MADDPG_L, IDDPG)."
    )


class FACMAC(MADDPG):
    """
    FACMAC: per-agent utilities Q_a(o_a, u_a), all agents in one call, mixed into Q_tot = g_psi(s, Q_1..Q_n) by a
    network whose weights come from hypernetworks on the global state (non-monotonic by default; see
    ``policy_kwargs=dict(mixer="monotonic" | "vdn")``). One TD loss on Q_tot with the team reward, against the
    target policies and the target mixer (eq. 7-8); the policy gradient is centralised: every agent's action comes
    from its current policy (eq. 9).

    The env's reward must be shared by the team: an env that declares individual rewards
    (``env.unwrapped.reward_type == "individual"``, e.g. simple tunnel) or whose agents receive different rewards
    at some step is refused with a ``ValueError``. The parameters are those of :class:`~sb3_marl.MADDPG`.
    """

    policy: FACMACPolicy
    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "LstmPolicy": FACMACLstmPolicy,
        "AttentionPolicy": FACMACAttentionPolicy,
        "TransformerPolicy": FACMACTransformerPolicy,
    }
    critic_mode: ClassVar[str] = "local"

    def _check_env(self, env: MultiAgentVecEnv) -> None:
        super()._check_env(env)
        for copy in env.envs:
            if getattr(getattr(copy, "unwrapped", copy), "reward_type", "team") == "individual":
                raise _individual_reward_error(f"the env {type(copy.unwrapped).__name__} gives each agent its own reward")

    def _store_transition(
        self,
        replay_buffer: MultiAgentReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray,
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        per_copy = np.asarray(reward).reshape(self.env.n_copies, self.env.n_agents)
        spread = np.ptp(per_copy, axis=1)
        if (spread > 1e-6 * np.maximum(1.0, np.abs(per_copy).max(axis=1))).any():
            raise _individual_reward_error(f"the agents received different rewards at one step: {per_copy.tolist()}")
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    def _critic_loss(self, data: MultiAgentReplayBufferSamples) -> tuple[th.Tensor, int]:
        team_reward = data.rewards[0]  # all agents share it (checked when stored)
        team_done = data.dones.amax(dim=0)
        with th.no_grad():
            next_actions = self._target_actions(data.next_actor_inputs)
            next_q_tot = self.critic_target(data.next_observations, data.next_states, next_actions)
            target = team_reward + (1.0 - team_done) * self.gamma * next_q_tot
        q_tot = self.critic(data.observations, data.states, data.actions)
        return (q_tot - target).pow(2).mean(), 1

    def _actor_loss(self, data: MultiAgentReplayBufferSamples) -> tuple[th.Tensor, int]:
        # Eq. 9: all agents' actions from their current policies, judged by the mixed Q_tot.
        q_tot = self.critic(data.observations, data.states, self.actor(*data.actor_inputs))
        return -q_tot.mean(), 1

    def learn(
        self: SelfFACMAC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "FACMAC",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfFACMAC:
        return super().learn(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)
