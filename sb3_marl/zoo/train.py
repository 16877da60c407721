"""``python -m sb3_marl.train``: rl_zoo3's ``train`` with our algorithms, envs and experiment manager.

Takes rl_zoo3's command line (``--algo``, ``--env``, ``-n``, ``--seed``, ``-f``, ``--eval-freq``, ``--save-freq``,
``-params``, ``-tb``, ``-P``, ``-optimize``, ``--storage``, ...) and writes its log layout
(``<log folder>/<algo>/<env>_<n>/``). Three flags of its own, taken out before rl_zoo3 reads the rest:

- ``--resume [PATH]``: continue the latest run of the same command (its log folder, algorithm and env), or the
  run folder PATH, from its latest training checkpoint, to the same ``-n`` total;
- ``--checkpoint-freq N``: a training checkpoint every N env steps (default: every 50,000 for runs longer than
  that; 0: none);
- ``--checkpoint-keep K``: keep the last K checkpoints (default 2).

Unlike rl_zoo3's, ``--num-threads`` defaults to 1 (one torch thread per run).
"""

import argparse
import contextlib
import sys
from collections.abc import Iterator

import rl_zoo3.train

from sb3_marl.zoo import ALGOS
from sb3_marl.zoo.hyperparams_opt import HYPERPARAMS_CONVERTER, HYPERPARAMS_SAMPLER
from sb3_marl.zoo.rl_zoo3_compat import MultiAgentExperimentManager, check_dict_arguments, patched, with_run_options


@contextlib.contextmanager
def zoo_patched(manager: type[MultiAgentExperimentManager] = MultiAgentExperimentManager) -> Iterator[None]:
    """
    Within the block, rl_zoo3 trains our algorithms on our envs (see :func:`~sb3_marl.zoo.rl_zoo3_compat.patched`).

    :param manager: the experiment manager (:func:`~sb3_marl.zoo.rl_zoo3_compat.with_run_options`)
    """
    with patched(ALGOS, HYPERPARAMS_SAMPLER, HYPERPARAMS_CONVERTER, manager):
        yield


def _run_options(argv: list[str]) -> tuple[type[MultiAgentExperimentManager], list[str]]:
    """Our flags out of the command line: the manager that carries them, and the rest for rl_zoo3."""
    parser = argparse.ArgumentParser(
        prog="python -m sb3_marl.train",
        add_help=False,
        description="sb3_marl's own options; rl_zoo3's follow. --num-threads defaults to 1 here (one torch thread per "
        "run); -conf also takes a shipped hyperparameter set's name (-conf reference).",
    )
    parser.add_argument(
        "--resume",
        nargs="?",
        const="",
        default=None,
        metavar="PATH",
        help="continue the latest run of this command (its log folder, algorithm and env), or the run folder PATH, "
        "from its latest training checkpoint, to the same -n total",
    )
    parser.add_argument(
        "--checkpoint-freq",
        type=int,
        default=None,
        metavar="N",
        help="a training checkpoint every N env steps (default: every 50,000 for runs longer than that; 0: none)",
    )
    parser.add_argument("--checkpoint-keep", type=int, default=2, metavar="K", help="keep the last K checkpoints")
    if "-h" in argv or "--help" in argv:
        print(parser.format_help())  # then rl_zoo3's own help, which exits
    options, rest = parser.parse_known_args(argv)
    check_dict_arguments(rest)
    if options.checkpoint_freq is not None and options.checkpoint_freq < 0:
        parser.error(f"--checkpoint-freq must be >= 0, got {options.checkpoint_freq}")
    if options.checkpoint_keep < 1:
        parser.error(f"--checkpoint-keep must be >= 1, got {options.checkpoint_keep}")
    if not any(arg == "--num-threads" or arg.startswith("--num-threads=") for arg in rest):
        # One torch thread per run: the update's small matrix products gain little from more, and two runs side by
        # side on two cores, each with torch's default of one thread per core, trained many times slower from
        # oversubscription (measured: docs/guide/zoo.md).
        rest = [*rest, "--num-threads", "1"]
    return with_run_options(options.resume, options.checkpoint_freq, options.checkpoint_keep), rest


def train(argv: list[str] | None = None) -> None:
    """
    Run rl_zoo3's training entry point on our algorithms.

    :param argv: the command line arguments (default: ``sys.argv[1:]``)
    """
    saved_argv = sys.argv
    manager, rest = _run_options(sys.argv[1:] if argv is None else argv)
    sys.argv = [sys.argv[0], *rest]
    try:
        with zoo_patched(manager):
            rl_zoo3.train.train()
    finally:
        sys.argv = saved_argv
