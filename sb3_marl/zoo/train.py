"""``python -m sb3_marl.train``: rl_zoo3's ``train`` with our algorithms, envs and experiment manager.

Takes rl_zoo3's command line (``--algo``, ``--env``, ``-n``, ``--seed``, ``-f``, ``--eval-freq``, ``--save-freq``,
``-params``, ``-tb``, ``-P``, ``-optimize``, ``--storage``, ...) and writes its log layout
(``<log folder>/<algo>/<env>_<n>/``).
"""

import contextlib
import sys
from collections.abc import Iterator
from typing import Any

import rl_zoo3.exp_manager
import rl_zoo3.train

from sb3_marl.zoo import ALGOS, register
from sb3_marl.zoo.exp_manager import MultiAgentExperimentManager
from sb3_marl.zoo.hyperparams_opt import HYPERPARAMS_CONVERTER, HYPERPARAMS_SAMPLER


@contextlib.contextmanager
def zoo_patched() -> Iterator[None]:
    """
    Within the block, rl_zoo3's modules see our algorithm table, optuna samplers and experiment manager, as its
    documentation does for external algorithm packages (by assigning its module-level tables); restored after.
    """
    register()
    replacements: list[tuple[Any, str, Any]] = [
        (rl_zoo3.train, "ALGOS", ALGOS),
        (rl_zoo3.train, "ExperimentManager", MultiAgentExperimentManager),
        (rl_zoo3.exp_manager, "ALGOS", ALGOS),
        (rl_zoo3.exp_manager, "HYPERPARAMS_SAMPLER", HYPERPARAMS_SAMPLER),
        (rl_zoo3.exp_manager, "HYPERPARAMS_CONVERTER", HYPERPARAMS_CONVERTER),
    ]
    saved = [(module, name, getattr(module, name)) for module, name, _ in replacements]
    try:
        for module, name, value in replacements:
            setattr(module, name, value)
        yield
    finally:
        for module, name, value in saved:
            setattr(module, name, value)


def train(argv: list[str] | None = None) -> None:
    """
    Run rl_zoo3's training entry point on our algorithms.

    :param argv: the command line arguments (default: ``sys.argv[1:]``)
    """
    saved_argv = sys.argv
    if argv is not None:
        sys.argv = [sys.argv[0], *argv]
    try:
        with zoo_patched():
            rl_zoo3.train.train()
    finally:
        sys.argv = saved_argv
