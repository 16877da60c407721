"""rl-zoo3 glue: ``python -m sb3_marl.train`` / ``python -m sb3_marl.enjoy`` and the paper's hyperparameter files.

Our algorithms, env names and optuna samplers are handed to rl_zoo3 by :mod:`sb3_marl.zoo.rl_zoo3_compat`, the one
module that reaches into rl_zoo3's internals. ``--env`` takes every registered env name
(:func:`~sb3_marl.common.env_util.list_envs`: the scenarios, mpe2's ids, and envs added with :func:`register_env`).
Needs the ``zoo`` extra.
"""

import importlib.util
from collections.abc import Callable

from pettingzoo import ParallelEnv
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_marl import FACMAC, IDDPG, MADDPG, MADDPG_L, MATD3
from sb3_marl.common import env_util
from sb3_marl.common.sequence import SEQUENCE_POLICIES

_missing = [name for name in ("rl_zoo3", "optuna", "yaml") if importlib.util.find_spec(name) is None]
if _missing:
    raise ImportError(f"sb3_marl.zoo needs {_missing}, which are not installed: pip install 'sb3_marl[zoo]'.")

from sb3_marl.zoo.rl_zoo3_compat import HYPERPARAMS_DIR, register_gym_id  # noqa: E402 (needs rl_zoo3)

# rl-zoo names -> classes. The ``maddpg_<actor>`` names are the paper's actor variants: the same class, with the
# sequence policy and its ``seq_len`` set in their hyperparameter files; ``facmac_sim`` and ``facmac_staged`` are
# FACMAC's variants of Figs. 5 and 6 (``utilities: simulated``, ``mixer_start: 1000000`` in their files).
ALGOS: dict[str, type[BaseAlgorithm]] = {
    "maddpg": MADDPG,
    "maddpg_l": MADDPG_L,
    "iddpg": IDDPG,
    "matd3": MATD3,
    "facmac": FACMAC,
    "facmac_sim": FACMAC,
    "facmac_staged": FACMAC,
}
#: ``maddpg_<kind>``: MADDPG with each registered sequence actor (``common/sequence/``)
SEQUENCE_ALGOS = [f"maddpg_{kind}" for kind in SEQUENCE_POLICIES]
ALGOS.update(dict.fromkeys(SEQUENCE_ALGOS, MADDPG))


def env_ids() -> list[str]:
    """The env ids ``--env`` accepts: every registered env name."""
    return list(env_util.list_envs())


def register_env(env_id: str, factory: Callable[..., ParallelEnv], description: str = "") -> None:
    """
    Make a PettingZoo parallel env trainable with ``python -m sb3_marl.train --env <env_id>`` (and usable by name
    everywhere else): call this in a module and pass the module with ``--gym-packages``. Its hyperparameters are
    the YAML entry named ``env_id``, or the ``default`` entry.

    :param env_id: the name to pass as ``--env``
    :param factory: called with the ``env_kwargs`` to build one copy of the env
    :param description: one line for ``list_envs``
    """
    env_util.register_env(env_id, factory, description)
    register_gym_id(env_id)


__all__ = ["ALGOS", "HYPERPARAMS_DIR", "SEQUENCE_ALGOS", "env_ids", "register_env"]
