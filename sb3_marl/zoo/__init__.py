"""rl-zoo3 glue: ``python -m sb3_marl.train`` / ``python -m sb3_marl.enjoy`` and the paper's hyperparameter files.

Our algorithms, env names and optuna samplers are handed to rl_zoo3 the way its documentation shows for
external algorithm packages (module-level ``ALGOS`` and sampler tables); env creation is rl_zoo3's
``ExperimentManager`` with the env built as our :class:`~sb3_marl.envs.MultiAgentVecEnv`
(:class:`~sb3_marl.zoo.exp_manager.MultiAgentExperimentManager`). Needs the ``zoo`` extra.
"""

import importlib.util
import pkgutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
from pettingzoo import ParallelEnv
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_marl import FACMAC, IDDPG, MADDPG, MADDPG_L, MATD3
from sb3_marl.envs import list_envs, make_vec_env

_missing = [name for name in ("rl_zoo3", "optuna", "yaml") if importlib.util.find_spec(name) is None]
if _missing:
    raise ImportError(f"sb3_marl.zoo needs {_missing}, which are not installed: pip install 'sb3_marl[zoo]'.")

HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"

# rl-zoo names -> classes. The ``maddpg_<actor>`` names are the paper's actor variants: the same class, with the
# sequence policy and its ``seq_len`` set in their hyperparameter files.
ALGOS: dict[str, type[BaseAlgorithm]] = {
    "maddpg": MADDPG,
    "maddpg_l": MADDPG_L,
    "iddpg": IDDPG,
    "matd3": MATD3,
    "facmac": FACMAC,
    "maddpg_lstm": MADDPG,
    "maddpg_attention": MADDPG,
    "maddpg_transformer": MADDPG,
}

# User envs registered with :func:`register_env`: env id -> factory(**env_kwargs) -> ParallelEnv
_CUSTOM_ENVS: dict[str, Callable[..., ParallelEnv]] = {}


def _mpe2_env_ids() -> list[str]:
    import mpe2

    return sorted(module.name for module in pkgutil.iter_modules(mpe2.__path__) if module.name.startswith("simple"))


def env_ids() -> list[str]:
    """The env ids ``--env`` accepts: the scenario names, the mpe2 env ids and the envs of :func:`register_env`."""
    return [*list_envs(), *_mpe2_env_ids(), *_CUSTOM_ENVS]


def _not_a_gym_env(**_: Any) -> None:
    raise TypeError(
        "This id names a PettingZoo ParallelEnv for sb3_marl, registered with gymnasium only so that rl_zoo3 finds "
        "it; build it with sb3_marl.envs.make_env / make_vec_env instead of gymnasium.make."
    )


def _register_gym_id(env_id: str) -> None:
    # rl_zoo3's train() refuses env ids that are not in gymnasium's registry
    if env_id not in gym.envs.registry:
        gym.register(id=env_id, entry_point=_not_a_gym_env)


def register_env(env_id: str, factory: Callable[..., ParallelEnv]) -> None:
    """
    Make a PettingZoo parallel env trainable with ``python -m sb3_marl.train --env <env_id>``: call this in a
    module and pass the module with ``--gym-packages``. Its hyperparameters are the YAML entry named ``env_id``,
    or the ``default`` entry.

    :param env_id: the name to pass as ``--env``
    :param factory: called with the ``env_kwargs`` to build one copy of the env
    """
    if not callable(factory):
        raise TypeError(f"register_env needs a factory returning a ParallelEnv, got {factory!r}.")
    _CUSTOM_ENVS[env_id] = factory
    _register_gym_id(env_id)


def make_zoo_vec_env(
    env_id: str,
    n_envs: int = 1,
    seed: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    monitor_dir: str | None = None,
):
    """
    The VecEnv for an ``--env`` id (see :func:`env_ids`).

    :param env_id: a scenario name, an mpe2 env id or an env of :func:`register_env`
    :param n_envs: number of env copies
    :param seed: seeds the copies ``seed, seed + 1, ...``
    :param env_kwargs: constructor arguments of the env
    :param monitor_dir: where to write the episodes' ``monitor.csv`` (None: not written)
    :return: the :class:`~sb3_marl.envs.MultiAgentVecEnv`
    """
    env_kwargs = dict(env_kwargs or {})
    if env_id in _CUSTOM_ENVS:
        factory = _CUSTOM_ENVS[env_id]
        return make_vec_env(lambda: factory(**env_kwargs), n_envs=n_envs, seed=seed, monitor_dir=monitor_dir)
    # make_vec_env knows the scenario names and mpe2 ids, and says so for any other name
    return make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs, monitor_dir=monitor_dir)


def register() -> None:
    """Register every known env id with gymnasium's registry (for rl_zoo3's check); idempotent."""
    for env_id in env_ids():
        _register_gym_id(env_id)


__all__ = ["ALGOS", "HYPERPARAMS_DIR", "env_ids", "make_zoo_vec_env", "register", "register_env"]
