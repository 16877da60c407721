"""Everything that reaches into rl_zoo3's internals, in one place: what a new rl_zoo3 release may break.

rl_zoo3 has no plug-in interface for external algorithm packages; its documentation has them assign its
module-level tables. Each name patched here (:data:`PATCHES`) or overridden in
:class:`MultiAgentExperimentManager` says why; ``tests/test_zoo.py`` checks that every one of them still exists in
the installed rl_zoo3 (:data:`USED_NAMES`), so a release that renames one fails a test, not a user's run.
"""

import contextlib
import json
import os
import socket
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any, ClassVar, NoReturn, cast

import gymnasium as gym
import optuna
import rl_zoo3.exp_manager
import rl_zoo3.train
import rl_zoo3.utils
from optuna.samplers import BaseSampler
from rl_zoo3.callbacks import TrialEvalCallback
from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.utils import get_latest_run_id
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from sb3_marl.common.callbacks import (
    EnvStepProgressBarCallback,
    MultiAgentEvalCallback,
    ProgressCSVCallback,
    TrainingCheckpointCallback,
)
from sb3_marl.common.checkpoint import peek_checkpoint
from sb3_marl.common.env_util import list_envs, make_vec_env
from sb3_marl.common.off_policy_algorithm import MultiAgentOffPolicyAlgorithm
from sb3_marl.common.vec_normalize import MultiAgentVecNormalize

HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
#: runs longer than this get a training checkpoint every this many env steps unless --checkpoint-freq says otherwise
DEFAULT_CHECKPOINT_FREQ = 50_000


def _not_a_gym_env(**_: Any) -> NoReturn:
    raise TypeError(
        "This id names a PettingZoo ParallelEnv for sb3_marl, registered with gymnasium only so that rl_zoo3 finds "
        "it; build it with sb3_marl.envs.make_env / make_vec_env instead of gymnasium.make."
    )


def register_gym_id(env_id: str) -> None:
    """
    Put ``env_id`` in gymnasium's registry, with an entry point that refuses to build a gymnasium env: rl_zoo3's
    ``train()`` refuses env ids that are not there (its ``--env`` check), and never builds the env itself here.

    :param env_id: an env name of :func:`~sb3_marl.common.env_util.list_envs`
    """
    if env_id not in gym.envs.registry:
        gym.register(id=env_id, entry_point=_not_a_gym_env)


class MultiAgentTrialEvalCallback(TrialEvalCallback, MultiAgentEvalCallback):
    """rl_zoo3's optuna ``TrialEvalCallback`` (reports and prunes trials), evaluating as :class:`MultiAgentEvalCallback`."""


#: our hyperparameters that take schedules in the zoo's forms, beside rl_zoo3's own (``learning_rate``, ...)
SCHEDULED = ("critic_learning_rate", "epsilon", "noise_rate")


def hyperparameter_sets(algo: str) -> list[str]:
    """The shipped hyperparameter sets beside the paper's that have a file for ``algo`` (``reference``, ...)."""
    return sorted(folder.name for folder in HYPERPARAMS_DIR.iterdir() if (folder / f"{algo}.yml").is_file())


def hyperparameter_file(algo: str, config: str | None) -> str:
    """
    The hyperparameter file of a run: for no ``-conf``, the paper's tables (``sb3_marl/zoo/hyperparams/<algo>.yml``);
    for the name of a shipped set, its file (``-conf reference``: ``hyperparams/reference/<algo>.yml``); any other
    value as rl_zoo3 reads it (a ``.yml`` or ``.py`` file, or a python module).

    :param algo: the zoo's algorithm name
    :param config: the ``-conf`` value
    :return: what rl_zoo3 reads
    """
    if config is None:
        return str(HYPERPARAMS_DIR / f"{algo}.yml")
    if any(sep in config for sep in "./\\"):
        return config
    path = HYPERPARAMS_DIR / config / f"{algo}.yml"
    if not path.is_file():
        sets = hyperparameter_sets(algo)
        raise ValueError(
            f"-conf {config}: there is no hyperparameter set {config!r} for {algo}; its shipped sets are {sets or 'none'} "
            "(without -conf: the paper's tables). Give a .yml or .py file for your own."
        )
    return str(path)


class MultiAgentExperimentManager(ExperimentManager):
    """
    rl_zoo3's experiment manager for PettingZoo parallel envs: same arguments, log layout and optuna flow.

    What differs (each an override of an rl_zoo3 method, listed in :data:`USED_NAMES`):

    - ``create_envs``: the env is our :class:`~sb3_marl.common.vec_env.MultiAgentVecEnv` (``n_envs`` copies),
      writing its episodes to ``<run>/monitor.csv`` in SB3's Monitor format; ``normalize`` wraps it in a
      :class:`~sb3_marl.common.vec_normalize.MultiAgentVecNormalize` (per agent); env wrappers, frame
      stacking and ``--vec-env subproc`` are clear errors (they would treat agents as envs, or be ignored); the
      evaluation env takes the training env's ``env_kwargs`` (also those of the hyperparameter file) unless
      ``--eval-env-kwargs`` is given;
    - ``__init__``: the default hyperparameter file is ``sb3_marl/zoo/hyperparams/<algo>.yml``, and ``-conf`` also
      takes the name of a shipped set (:func:`hyperparameter_file`);
    - ``_preprocess_schedules``: ``critic_learning_rate``, ``epsilon`` and ``noise_rate`` accept the same forms as
      ``learning_rate`` (``lin_0.1``: a linear decay from 0.1 to 0);
    - ``is_atari`` ... ``is_panda_gym``: our env ids are not gymnasium envs, none of rl_zoo3's env-family special
      cases apply (they would look the id up in gymnasium's registry and import env packages);
    - ``_create_sampler``: with a shared ``--storage`` each worker seeds its optuna sampler independently (the same
      ``--seed`` in every worker would make them all propose the same trials);
    - ``objective``: every optuna trial records the worker (``host:pid``) that ran it, in its ``worker`` attribute;
    - ``create_callbacks``, ``_load_pretrained_agent``, ``learn``: training checkpoints and ``--resume`` (below),
      and ``<run>/progress.csv``: every table the logger dumps (:class:`~sb3_marl.common.callbacks.ProgressCSVCallback`),
      at any ``--verbose``.

    Training checkpoints (:class:`~sb3_marl.common.callbacks.TrainingCheckpointCallback`, the last
    ``checkpoint_keep`` kept in the run folder) are written every ``checkpoint_freq`` env steps; by default every
    :data:`DEFAULT_CHECKPOINT_FREQ` steps for runs longer than that, 0 turns them off. With ``resume`` set (``""``:
    this command's latest run folder; else a run folder), the run continues from its latest checkpoint: the same
    folder, the same step count and total (``-n``), no second warm-up, ``monitor.csv``, ``evaluations.npz`` and
    ``progress.csv`` continued from the checkpoint's step.
    """

    #: the run options of one ``train`` call (see :func:`with_run_options`)
    checkpoint_freq: ClassVar[int | None] = None
    checkpoint_keep: ClassVar[int] = 2
    resume: ClassVar[str | None] = None

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.config = hyperparameter_file(self.algo, kwargs.get("config"))
        self._checkpoint: str | None = None
        self._resumed: dict[str, Any] = {}
        if self.resume is not None:
            self._continue_run(self.resume or os.path.join(self.log_path, f"{self.env_name}_{self._latest_run_id()}"))

    def _latest_run_id(self) -> int:
        run_id = get_latest_run_id(self.log_path, self.env_name)
        if run_id == 0:
            self._no_run(f"there is no run of {self.env_name} in {self.log_path}")
        return run_id

    def _no_run(self, why: str) -> NoReturn:
        raise ValueError(f"--resume: {why}. Start the run without --resume, or give the run folder: --resume PATH.")

    def _continue_run(self, folder: str) -> None:
        checkpoints = TrainingCheckpointCallback(1, folder).checkpoints() if os.path.isdir(folder) else []
        if not checkpoints:
            self._no_run(f"{folder} holds no training checkpoint (checkpoint_<steps>_steps.ckpt)")
        self._checkpoint = checkpoints[-1]
        self._resumed = peek_checkpoint(self._checkpoint)
        print(f"Resuming {folder} from {self._checkpoint} (step {self._resumed['num_timesteps']})")
        self.save_path, self.params_path = folder, os.path.join(folder, self.env_name)
        # rl_zoo3 then calls _load_pretrained_agent instead of building a new model
        self.continue_training = True

    def create_callbacks(self) -> None:
        super().create_callbacks()
        freq = self.checkpoint_freq
        if freq is None:
            freq = DEFAULT_CHECKPOINT_FREQ if self.n_timesteps > DEFAULT_CHECKPOINT_FREQ else 0
        if freq > 0 and not self.optimize_hyperparameters:
            self.callbacks.append(TrainingCheckpointCallback(freq, self.save_path, keep=self.checkpoint_keep))
        if not self.optimize_hyperparameters:
            keep_until = self._resumed["num_timesteps"] if self._checkpoint is not None else None
            self.callbacks.append(ProgressCSVCallback(os.path.join(self.save_path, "progress.csv"), keep_until))
        if self._checkpoint is not None:
            for callback in self.callbacks:
                if isinstance(callback, MultiAgentEvalCallback):
                    callback.continue_history(self._resumed["num_timesteps"])

    def _load_pretrained_agent(self, hyperparams: dict[str, Any], env: VecEnv) -> BaseAlgorithm:
        if self._checkpoint is None:
            # A normalised agent continues from its saved statistics, as rl_zoo3's VecNormalize.load beside the agent
            # does: its zip holds them, and `load` wraps a raw env in them (a normalised env would keep its own, new)
            if isinstance(env, MultiAgentVecNormalize) and _holds_statistics(self.trained_agent):
                env = env.venv
            return super()._load_pretrained_agent(hyperparams, env)
        # rl_zoo3's own table, which `patched` sets to ours
        algo = cast(type[MultiAgentOffPolicyAlgorithm], rl_zoo3.exp_manager.ALGOS[self.algo])
        return algo.load_checkpoint(self._checkpoint, env=env, device=self.device)

    def learn(self, model: BaseAlgorithm) -> None:
        if self._checkpoint is None:
            return super().learn(model)
        # The same total (-n): the steps left, continuing the step count (no second warm-up)
        remaining = self.n_timesteps - model.num_timesteps
        kwargs: dict[str, Any] = {"reset_num_timesteps": False}
        if self.log_interval > -1:
            kwargs["log_interval"] = self.log_interval
        elif self.log_interval < -1:
            kwargs["log_interval"] = None
        if self.callbacks:
            kwargs["callback"] = self.callbacks
        try:
            if remaining > 0:
                model.learn(remaining, **kwargs)
            else:
                print(f"The run already has {model.num_timesteps} of its {self.n_timesteps} steps.")
        except KeyboardInterrupt:
            pass  # as rl_zoo3's: the model is saved
        finally:
            if model.env is not None:
                model.env.close()

    @staticmethod
    def _not_a_gym_family(env_id: str) -> bool:
        return False

    is_atari = is_minigrid = is_bullet = is_robotics_env = is_panda_gym = _not_a_gym_family

    @staticmethod
    def _preprocess_schedules(hyperparams: dict[str, Any]) -> dict[str, Any]:
        hyperparams = ExperimentManager._preprocess_schedules(hyperparams)
        for name in SCHEDULED:
            # rl_zoo3's conversion of a learning rate ("lin_<start>", or a number to a constant schedule); the
            # exploration settings keep their floats
            if name in hyperparams and (name == "critic_learning_rate" or isinstance(hyperparams[name], str)):
                converted = ExperimentManager._preprocess_schedules({"learning_rate": hyperparams[name]})
                hyperparams[name] = converted["learning_rate"]
        return hyperparams

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        """
        :param n_envs: the number of env copies. The name is rl_zoo3's, forced by the signature it calls (and the
            hyperparameter ``n_envs`` of a file sets it); each copy is ``n_agents`` of SB3's envs, the VecEnv's slots,
            so this is ``make_vec_env``'s ``n_copies``, not SB3's ``n_envs``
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
        # A resumed run continues its monitor file after the episodes its checkpoint had written
        keep_rows = self._resumed.get("monitor_rows") if log_dir is not None else None
        env_kwargs = self.env_kwargs
        # rl_zoo3 keeps the command line's env_kwargs for evaluation even when the file sets some; its private
        # `_eval_env_kwargs_args` (the --eval-env-kwargs given) tells whether the user asked for other ones.
        if eval_env and self._eval_env_kwargs_args is not None:
            env_kwargs = self.eval_env_kwargs
        venv = make_vec_env(
            self.env_name.gym_id,
            n_copies=n_envs,
            seed=self.seed,
            env_kwargs=env_kwargs,
            monitor_dir=log_dir,
            monitor_keep_rows=keep_rows,
        )
        if not self.normalize:
            return venv
        # rl_zoo3's `normalize` (True or a dict of VecNormalize's arguments, with the algorithm's gamma), per agent;
        # the evaluation env's statistics are frozen and its rewards raw, as rl_zoo3's `_maybe_normalize` sets them
        kwargs = {**self.normalize_kwargs, **({"training": False, "norm_reward": False} if eval_env else {})}
        return MultiAgentVecNormalize(venv, **kwargs)

    def _create_sampler(self, sampler_method: str) -> BaseSampler:
        if self.storage is None:
            return super()._create_sampler(sampler_method)
        # rl_zoo3's sampler reads `self.seed`; None makes optuna seed it from the OS, for this call only.
        # (ignore: rl_zoo3 declares `seed` an int, though the optuna samplers it makes take None)
        seed, self.seed = self.seed, None  # type: ignore[assignment]
        try:
            return super()._create_sampler(sampler_method)
        finally:
            self.seed = seed

    def objective(self, trial: optuna.Trial) -> float:
        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        return super().objective(trial)


#: (module, name, what replaces it, why): rl_zoo3's module-level names that :func:`patched` replaces. What replaces
#: a name is one of :func:`patched`'s arguments (named by a string) or one of our classes.
PATCHES: list[tuple[Any, str, Any, str]] = [
    (rl_zoo3.train, "ALGOS", "algos", "train() validates --algo against it and looks the class up"),
    (rl_zoo3.train, "ExperimentManager", "manager", "train() builds the manager by this name"),
    (rl_zoo3.exp_manager, "ALGOS", "algos", "the manager builds and loads the model from it"),
    (rl_zoo3.exp_manager, "HYPERPARAMS_SAMPLER", "samplers", "the manager's optuna objective samples with it (-optimize)"),
    (rl_zoo3.exp_manager, "HYPERPARAMS_CONVERTER", "converters", "the manager converts a stored trial with it (--trial-id)"),
    (rl_zoo3.exp_manager, "EvalCallback", MultiAgentEvalCallback, "create_callbacks builds it: ours counts episodes once"),
    (rl_zoo3.exp_manager, "TrialEvalCallback", MultiAgentTrialEvalCallback, "objective builds it: ours counts episodes once"),
    (rl_zoo3.exp_manager, "ProgressBarCallback", EnvStepProgressBarCallback, "create_callbacks builds it for -P: env steps"),
]

#: the module-level rl_zoo3 names this module reads without replacing them
READ_NAMES = {"rl_zoo3.train": ["train", "StoreDict"], "rl_zoo3.exp_manager": ["ExperimentManager"]}

#: every rl_zoo3 name this module relies on: module attributes (:data:`PATCHES` and :data:`READ_NAMES`), then
#: ExperimentManager's methods and attributes
USED_NAMES: dict[str, list[str]] = {
    **{
        module: [name for patched_module, name, _, _ in PATCHES if patched_module.__name__ == module] + read
        for module, read in READ_NAMES.items()
    },
    "ExperimentManager methods": ["create_envs", "_preprocess_schedules", "is_atari", "is_minigrid", "is_bullet",
                                  "is_robotics_env", "is_panda_gym", "_create_sampler", "objective", "create_callbacks",
                                  "_load_pretrained_agent", "learn"],
    "ExperimentManager attributes": ["config", "algo", "vec_env_class", "normalize", "normalize_kwargs", "frame_stack",
                                     "env_wrapper", "vec_env_wrapper", "save_path", "params_path", "log_path",
                                     "env_kwargs", "eval_env_kwargs", "_eval_env_kwargs_args", "env_name", "seed",
                                     "storage", "args", "continue_training", "callbacks", "n_timesteps", "log_interval",
                                     "optimize_hyperparameters", "device"],
}


def with_run_options(
    resume: str | None = None, checkpoint_freq: int | None = None, checkpoint_keep: int = 2
) -> type[MultiAgentExperimentManager]:
    """
    The experiment manager of one ``train`` call, with its run options (see :class:`MultiAgentExperimentManager`).

    :param resume: None (a new run), ``""`` (continue this command's latest run) or a run folder
    :param checkpoint_freq: env steps between training checkpoints (None: the default, 0: none)
    :param checkpoint_keep: how many checkpoints to keep
    """
    options = {"resume": resume, "checkpoint_freq": checkpoint_freq, "checkpoint_keep": checkpoint_keep}
    return type(MultiAgentExperimentManager.__name__, (MultiAgentExperimentManager,), options)


@contextlib.contextmanager
def patched(
    algos: dict[str, Any],
    samplers: dict[str, Any],
    converters: dict[str, Any],
    manager: type[MultiAgentExperimentManager] = MultiAgentExperimentManager,
) -> Iterator[None]:
    """
    Within the block, rl_zoo3 sees our algorithms, optuna samplers, experiment manager and callbacks (:data:`PATCHES`),
    and every registered env name is in gymnasium's registry; rl_zoo3's names are restored after.

    :param algos: rl-zoo algorithm names -> classes
    :param samplers: algorithm names -> optuna samplers
    :param converters: algorithm names -> trial parameter converters
    :param manager: the experiment manager class (:func:`with_run_options`)
    """
    for env_id in list_envs():
        register_gym_id(env_id)
    arguments = {"algos": algos, "samplers": samplers, "converters": converters, "manager": manager}
    saved = [(module, name, getattr(module, name)) for module, name, _, _ in PATCHES]
    try:
        for module, name, replacement, _ in PATCHES:
            setattr(module, name, arguments[replacement] if isinstance(replacement, str) else replacement)
        yield
    finally:
        for module, name, value in saved:
            setattr(module, name, value)


#: rl_zoo3's command-line options whose values are ``key:value`` pairs evaluated as Python (its ``StoreDict``)
DICT_OPTIONS = ("-params", "--hyperparams", "--env-kwargs", "--eval-env-kwargs")


def check_dict_arguments(argv: list[str]) -> None:
    """
    Evaluate the ``key:value`` arguments of :data:`DICT_OPTIONS` as rl_zoo3's ``StoreDict`` will (``eval`` in
    ``rl_zoo3.utils``'s namespace), and raise a ``ValueError`` naming the one that fails: rl_zoo3 raises the bare
    ``SyntaxError`` or ``NameError``, without saying which parameter it was.

    :param argv: the command line
    """
    option = None
    for arg in argv:
        if arg.startswith("-") and not arg[1:2].isdigit():
            option = arg if arg in DICT_OPTIONS else None
            continue
        if option is None:
            continue
        key, _, value = arg.partition(":")
        try:
            eval(value, dict(vars(rl_zoo3.utils)))  # what StoreDict does with it
        except Exception as error:
            raise ValueError(
                f"{option} {arg}: the value of {key!r} is not a Python expression rl_zoo3 can evaluate "
                f"({type(error).__name__}: {error}). Give key:value with a Python value; strings need inner quotes, "
                "e.g. -params policy:\"'LstmPolicy'\" seq_len:5."
            ) from error


def _holds_statistics(model_path: str) -> bool:
    """Whether a saved model holds the normalisation statistics it was trained with (SB3 keeps them out; we do not)."""
    with zipfile.ZipFile(model_path) as archive:
        return json.loads(archive.read("data")).get("_vec_normalize_env") is not None
