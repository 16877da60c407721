"""MADDPG-L: critics Q_a(s, u_a) on the global state and the agent's own action (paper eq. 12-13)."""

from typing import ClassVar, TypeVar

from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_marl.maddpg.maddpg import MADDPG

SelfMADDPG_L = TypeVar("SelfMADDPG_L", bound="MADDPG_L")


class MADDPG_L(MADDPG):
    """
    MADDPG-L: as :class:`~sb3_marl.MADDPG`, but agent a's critic sees the global state and only its own
    action, Q_a(s, u_a), so its input no longer grows with the number of agents' actions.
    """

    critic_mode: ClassVar[str] = "own"

    def learn(
        self: SelfMADDPG_L,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "MADDPG_L",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfMADDPG_L:
        return super().learn(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)
