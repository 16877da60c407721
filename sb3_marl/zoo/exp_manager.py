"""rl_zoo3's ``ExperimentManager`` with our env, hyperparameter files, progress bar and optuna workers."""

import os
import socket
from typing import Any

import optuna
from optuna.samplers import BaseSampler
from rl_zoo3.exp_manager import ExperimentManager
from stable_baselines3.common.callbacks import ProgressBarCallback
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from sb3_marl.common.off_policy_algorithm import EnvStepProgressBarCallback
from sb3_marl.zoo import HYPERPARAMS_DIR, make_zoo_vec_env


class MultiAgentExperimentManager(ExperimentManager):
    """
    rl_zoo3's experiment manager for PettingZoo parallel envs: same arguments, log layout and optuna flow.

    What differs:

    - the env is our :class:`~sb3_marl.envs.MultiAgentVecEnv` (``n_envs`` copies), writing its episodes to
      ``<run>/monitor.csv`` in SB3's Monitor format;
    - the default hyperparameter file is ``sb3_marl/zoo/hyperparams/<algo>.yml``;
    - the evaluation env takes the training env's ``env_kwargs`` (also those of the hyperparameter file) unless
      ``--eval-env-kwargs`` is given;
    - ``critic_learning_rate`` accepts the same forms as ``learning_rate`` (a number or ``"lin_<value>"``);
    - ``-P`` shows a progress bar counted in env steps (SB3's counts VecEnv slots, once per agent);
    - with a shared ``--storage`` each worker seeds its optuna sampler independently (the same ``--seed`` in
      every worker would make them all propose the same trials);
    - every optuna trial records the worker (``host:pid``) that ran it, in its ``worker`` user attribute.
    """

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        if kwargs.get("config") is None:
            self.config = str(HYPERPARAMS_DIR / f"{self.algo}.yml")

    @staticmethod
    def _not_a_gym_family(env_id: str) -> bool:
        return False

    # Our env ids are not gymnasium envs: none of rl_zoo3's env-family special cases apply.
    is_atari = is_minigrid = is_bullet = is_robotics_env = is_panda_gym = _not_a_gym_family

    @staticmethod
    def _preprocess_schedules(hyperparams: dict[str, Any]) -> dict[str, Any]:
        hyperparams = ExperimentManager._preprocess_schedules(hyperparams)
        if "critic_learning_rate" in hyperparams:
            critic = ExperimentManager._preprocess_schedules({"learning_rate": hyperparams["critic_learning_rate"]})
            hyperparams["critic_learning_rate"] = critic["learning_rate"]
        return hyperparams

    def create_callbacks(self) -> None:
        super().create_callbacks()
        # SB3's progress bar advances by the VecEnv's slots, i.e. once per agent; ours by env steps
        self.callbacks = [
            EnvStepProgressBarCallback() if type(callback) is ProgressBarCallback else callback for callback in self.callbacks
        ]

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        """
        :param n_envs: number of env copies
        :param eval_env: whether it is the evaluation env (not logged; ``eval_env_kwargs``)
        :param no_log: do not write the monitor file (hyperparameter optimization)
        :return: the multi-agent VecEnv
        """
        if self.vec_env_class is not DummyVecEnv:
            raise ValueError(
                f"--vec-env {self.args.vec_env} is not supported: the env copies (n_envs) step in this process, "
                "inside the multi-agent VecEnv. Leave --vec-env at its default."
            )
        unsupported = {
            "normalize": self.normalize,
            "frame_stack": self.frame_stack,
            "env_wrapper": self.env_wrapper,
            "vec_env_wrapper": self.vec_env_wrapper,
        }
        given = [key for key, value in unsupported.items() if value]
        if given:
            raise ValueError(
                f"The hyperparameters {given} wrap the env, which the multi-agent VecEnv does not support "
                "(a wrapper would treat each agent as an env); remove them from the hyperparameter file."
            )
        log_dir = None if eval_env or no_log else self.save_path
        env_kwargs = self.env_kwargs
        if eval_env and self._eval_env_kwargs_args is not None:
            # rl_zoo3 keeps the command line's env_kwargs for evaluation even when the file sets some: without
            # --eval-env-kwargs the evaluation env is built as the training env
            env_kwargs = self.eval_env_kwargs
        env_id = self.env_name.gym_id
        return make_zoo_vec_env(env_id, n_envs=n_envs, seed=self.seed, env_kwargs=env_kwargs, monitor_dir=log_dir)

    def _create_sampler(self, sampler_method: str) -> BaseSampler:
        if self.storage is None:
            return super()._create_sampler(sampler_method)
        # Workers sharing a storage are usually started with the same command line: seeded alike, their samplers
        # would propose the same trials, so each worker draws its sampler's seed from the OS
        seed, self.seed = self.seed, None
        try:
            return super()._create_sampler(sampler_method)
        finally:
            self.seed = seed

    def objective(self, trial: optuna.Trial) -> float:
        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        return super().objective(trial)
