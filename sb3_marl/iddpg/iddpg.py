"""IDDPG: independent DDPG per agent, critics Q_a(o_a, u_a)."""

from typing import ClassVar, TypeVar

from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_marl.maddpg.maddpg import MADDPG

SelfIDDPG = TypeVar("SelfIDDPG", bound="IDDPG")


class IDDPG(MADDPG):
    """
    Independent DDPG: each agent learns alone, its critic sees only its own observation and action,
    Q_a(o_a, u_a). All agents still train in one batched call.
    """

    critic_mode: ClassVar[str] = "local"

    def learn(
        self: SelfIDDPG,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "IDDPG",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfIDDPG:
        return super().learn(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)
