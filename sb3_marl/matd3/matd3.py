"""MATD3: MADDPG with TD3's twin critics, target policy smoothing and delayed actor updates."""

from typing import Any, ClassVar, TypeVar

from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_marl.common.policies import CRITIC_MODES
from sb3_marl.maddpg.maddpg import MADDPG

SelfMATD3 = TypeVar("SelfMATD3", bound="MATD3")


class MATD3(MADDPG):
    """
    Multi-agent TD3 (Ackermann et al., 2019), as SB3's TD3 extends DDPG: two critics per agent with the minimum of
    their targets in the TD target, clipped Gaussian noise on the target policies' actions, and the actors (and
    all target networks) updated once every ``policy_delay`` critic updates.

    The critic input is an argument: ``"joint"`` (MADDPG's Q_a(s, u_1..u_n), the default), ``"own"``
    (MADDPG-L's Q_a(s, u_a)) or ``"local"`` (IDDPG's Q_a(o_a, u_a)).

    :param policy: the policy model to use ("MlpPolicy", ...)
    :param env: the env to learn from (see :class:`~sb3_marl.common.off_policy_algorithm.MultiAgentOffPolicyAlgorithm`)
    :param critic_mode: the critic input, ``"joint"``, ``"own"`` or ``"local"``
    :param policy_delay: critic updates per actor (and target) update
    :param target_policy_noise: standard deviation of the target smoothing noise, in the scaled action space [-1, 1]
    :param target_noise_clip: the smoothing noise is clipped to [-clip, clip]
    :param kwargs: the other arguments of :class:`~sb3_marl.MADDPG`
    """

    n_critics: ClassVar[int] = 2

    def __init__(
        self,
        policy: Any,
        env: Any,
        critic_mode: str = "joint",
        policy_delay: int = 2,
        target_policy_noise: float = 0.2,
        target_noise_clip: float = 0.5,
        **kwargs: Any,
    ):
        if critic_mode not in CRITIC_MODES:
            raise ValueError(f"critic_mode must be one of {CRITIC_MODES}, got {critic_mode!r}.")
        if policy_delay < 1:
            raise ValueError(f"policy_delay must be at least 1, got {policy_delay}.")
        if target_policy_noise < 0 or target_noise_clip < 0:
            raise ValueError(
                f"target_policy_noise ({target_policy_noise}) and target_noise_clip ({target_noise_clip}) must be >= 0."
            )
        # Instance attributes: saved with the model and restored before `_setup_model` on load.
        self.critic_mode = critic_mode  # type: ignore[misc]
        self.policy_delay = policy_delay
        self.target_policy_noise = target_policy_noise
        self.target_noise_clip = target_noise_clip
        super().__init__(policy, env, **kwargs)

    def learn(
        self: SelfMATD3,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "MATD3",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfMATD3:
        return super().learn(total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar)
