"""``python -m sb3_marl.train``: rl_zoo3's ``train`` with our algorithms, envs and experiment manager.

Takes rl_zoo3's command line (``--algo``, ``--env``, ``-n``, ``--seed``, ``-f``, ``--eval-freq``, ``--save-freq``,
``-params``, ``-tb``, ``-P``, ``-optimize``, ``--storage``, ...) and writes its log layout
(``<log folder>/<algo>/<env>_<n>/``).
"""

import contextlib
import sys
from collections.abc import Iterator

import rl_zoo3.train

from sb3_marl.zoo import ALGOS
from sb3_marl.zoo.hyperparams_opt import HYPERPARAMS_CONVERTER, HYPERPARAMS_SAMPLER
from sb3_marl.zoo.rl_zoo3_compat import patched


@contextlib.contextmanager
def zoo_patched() -> Iterator[None]:
    """Within the block, rl_zoo3 trains our algorithms on our envs (see :func:`~sb3_marl.zoo.rl_zoo3_compat.patched`)."""
    with patched(ALGOS, HYPERPARAMS_SAMPLER, HYPERPARAMS_CONVERTER):
        yield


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
