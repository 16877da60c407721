"""A study's training diagnostics over time, read from its runs' logs: did the actors saturate, did the utilities die?

The zoo logs SB3's table once per log interval into each run's ``train.log`` (``train/action_saturation``, FACMAC's
``train/utility_std``, ``train/q_mean``, ...; see the training guide). This script reads those tables back and prints,
per run, a key's value at the first logged step at or after each of ``--at`` (in env steps), its last value, and its
lowest and highest after the first update. Logs are not committed, so it runs where the study ran.

Usage::

    python benchmarks/train_diagnostics.py results/fig4-facmac-300000 --key train/utility_std --at 50000 150000
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from sb3_marl.study.runner import tasks
from sb3_marl.study.spec import load_study

#: a row of SB3's stdout table: ``| key | value |``; a section's header row has no value (``| train/ |  |``)
_ROW = re.compile(r"^\|\s*(\S+)\s*\|\s*(\S*)\s*\|$")


def logged_tables(log: Path) -> list[dict[str, float]]:
    """
    Every table SB3's stdout logger wrote into ``log``, with its keys as ``section/key``.

    :param log: a run's ``train.log``
    :return: one dict per table, in the order written (a resumed run's log holds every attempt's tables)
    """
    tables: list[dict[str, float]] = []
    table: dict[str, float] = {}
    section = ""
    for line in log.read_text(errors="replace").splitlines():
        if line.startswith("---"):
            if table:
                tables.append(table)
            table, section = {}, ""
            continue
        match = _ROW.match(line.strip())
        if match is None:
            continue
        key, value = match.groups()
        if not value:
            section = key
            continue
        try:
            table[section + key] = float(value)
        except ValueError:  # a value SB3 truncated or a string: not a number to report
            continue
    if table:
        tables.append(table)
    return tables


def series(log: Path, key: str) -> list[tuple[int, float]]:
    """
    ``key``'s logged values against ``time/total_timesteps``; where a resumed run logged a step twice, the last.

    :param log: a run's ``train.log``
    :param key: e.g. ``train/action_saturation``
    :return: (env steps, value), sorted by steps
    """
    values = {int(t["time/total_timesteps"]): t[key] for t in logged_tables(log) if key in t and "time/total_timesteps" in t}
    return sorted(values.items())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="a study's results, with its study.json")
    parser.add_argument("--key", default="train/action_saturation", help="the logged key (default: %(default)s)")
    parser.add_argument("--at", type=int, nargs="*", default=[], help="env steps to report the value at")
    parser.add_argument("--seeds", type=int, nargs="+", default=None, help="the seeds run (default: the study's)")
    parser.add_argument("--cells", nargs="+", default=None, help="only these cells, as LABEL or LABEL/ENV")
    args = parser.parse_args()
    budget = json.loads((args.folder / "study.json").read_text())
    study = load_study(budget.pop("name")).with_budget(args.seeds, **budget).with_cells(args.cells)
    print(
        f"{args.key}: " + "".join(f"at {step:,} | " for step in args.at) + "last (step) | min | max (after the first update)"
    )
    for task in tasks(study, args.folder):
        log = task.log_folder / "train.log"
        points = series(log, args.key) if log.exists() else []
        name = f"{task.cell.label}/{task.cell.env}/seed_{task.seed}"
        if not points:
            print(f"{name}: {args.key} not logged" + ("" if log.exists() else " (no train.log)"))
            continue
        at = [next((f"{v:.4g}" for s, v in points if s >= step), "-") for step in args.at]
        trained = [v for s, v in points if s > study.learning_starts] or [v for _, v in points]
        last_step, last = points[-1]
        print(
            f"{name}: "
            + "".join(f"{v} | " for v in at)
            + f"{last:.4g} ({last_step:,}) | {min(trained):.4g} | {max(trained):.4g}"
        )


if __name__ == "__main__":
    main()
