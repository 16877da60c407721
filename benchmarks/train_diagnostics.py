"""A study's training diagnostics over time, read from its runs' logs: did the actors saturate, did the utilities die?

The zoo writes every table the logger dumps (``train/action_saturation``, FACMAC's ``train/utility_std``,
``train/q_mean``, ...; see the training guide) to each run's ``progress.csv``, one of the small results a study
commits. This script reads those rows back and prints, per run, a key's value at the first logged step at or after
each of ``--at`` (in env steps), its last value, and its lowest and highest after the first update. Runs made before
the zoo wrote ``progress.csv`` have only the stdout tables of the study's ``train.log``, which is not committed: for
them it reads those tables, where the study ran.

Usage::

    python benchmarks/train_diagnostics.py results/fig4-facmac-300000 --key train/utility_std --at 50000 150000
"""

from __future__ import annotations

import argparse
import csv
import re
from pathlib import Path

from sb3_marl.study.runner import folder_study, tasks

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


def progress_rows(progress: Path) -> list[dict[str, float]]:
    """
    The rows of a run's ``progress.csv``, with the numbers of each (empty cells and strings left out).

    :param progress: the file
    :return: one dict per row, in the order written
    """
    rows = []
    with open(progress, newline="") as file:
        for row in csv.DictReader(file):
            numbers = {}
            for key, value in row.items():
                try:
                    numbers[key] = float(value)
                except (TypeError, ValueError):
                    continue
            rows.append(numbers)
    return rows


def series(tables: list[dict[str, float]], key: str) -> list[tuple[int, float]]:
    """
    ``key``'s logged values against ``time/total_timesteps``; where a step was logged twice (an evaluation's dump,
    or a resumed run's log holding every attempt's tables), the last.

    :param tables: a run's logged rows (:func:`progress_rows` or :func:`logged_tables`)
    :param key: e.g. ``train/action_saturation``
    :return: (env steps, value), sorted by steps
    """
    values = {int(t["time/total_timesteps"]): t[key] for t in tables if key in t and "time/total_timesteps" in t}
    return sorted(values.items())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="a study's results, with its study.json")
    parser.add_argument("--key", default="train/action_saturation", help="the logged key (default: %(default)s)")
    parser.add_argument("--at", type=int, nargs="*", default=[], help="env steps to report the value at")
    parser.add_argument("--seeds", type=int, nargs="+", default=None, help="the seeds run (default: the study's)")
    parser.add_argument("--cells", nargs="+", default=None, help="only these cells, as LABEL or LABEL/ENV")
    args = parser.parse_args()
    study = folder_study(args.folder, args.seeds, args.cells)
    print(
        f"{args.key}: " + "".join(f"at {step:,} | " for step in args.at) + "last (step) | min | max (after the first update)"
    )
    for task in tasks(study, args.folder):
        progress, log = task.run_folder / "progress.csv", task.log_folder / "train.log"
        if progress.exists():
            points = series(progress_rows(progress), args.key)
        else:
            points = series(logged_tables(log), args.key) if log.exists() else []
        name = f"{task.cell.label}/{task.cell.env}/seed_{task.seed}"
        if not points:
            found = progress.exists() or log.exists()
            print(f"{name}: {args.key} not logged" + ("" if found else " (neither progress.csv nor train.log)"))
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
