"""What good looks like: per env, the references beside the untrained policy and the best learned final score.

Reads the committed studies' folders (their ``verdicts.json``, written by ``python -m sb3_marl.study report``, and
their runs' evaluations) and prints one markdown row per env: the zero action, random actions, the untrained policy
(the mean of every run's evaluations up to ``learning_starts``, where the actors have not been updated yet; a run
read in place by several of the studies counts once), the
scripted controller, the best final IQM of any cell (with the cell and the study) and that score normalised,
``(R - R_zero) / (R_scripted - R_zero)``. ``--extra`` adds rows measured elsewhere (e.g. mpe2's spread of
``benchmarks/learning.py``), as ``ENV=LEARNED`` with the references computed here.

Usage::

    python benchmarks/what_good_looks_like.py results/fig4-300000 results/fig8-300000 ... results/learn-300000
    python benchmarks/what_good_looks_like.py results/fig4-300000 --extra "simple_spread_v4=-46.4" \\
        --extra-kwargs '{"N": 3, "max_cycles": 25}'
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from sb3_marl.study.references import compute_references, normalised
from sb3_marl.study.report import finished_tasks
from sb3_marl.study.runner import folder_study
from sb3_marl.study.stats import load_curve


def untrained(folder: Path, env: str, seen: set[Path]) -> list[np.ndarray]:
    """The evaluation returns up to ``learning_starts`` of every finished run on ``env`` that is not in ``seen``.

    ``seen`` collects the run folders already counted, so that a cell read in place from another study's folder
    (e.g. learn's MADDPG cells, which are Fig. 8's runs) counts once.
    """
    study = folder_study(folder)
    values = []
    for task in finished_tasks(study, folder):
        run = task.run_folder.resolve()
        if task.cell.env == env and run not in seen:
            seen.add(run)
            curve = load_curve(task.run_folder)
            values.append(curve.returns[curve.steps <= study.learning_starts])
    return values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path, help="study folders with a report")
    parser.add_argument("--extra", nargs="*", default=[], help="ENV=LEARNED rows measured elsewhere")
    parser.add_argument("--extra-kwargs", default="{}", help="the env_kwargs of the --extra envs (JSON)")
    args = parser.parse_args()
    rows: dict[str, dict] = {}
    seen: set[Path] = set()
    for folder in args.folders:
        verdicts = json.loads((folder / "verdicts.json").read_text())
        references = json.loads((folder / "references.json").read_text())
        by_env = {entry["env"]: entry for entry in references.values()
                  if entry["env_kwargs"] == verdicts["references"].get(entry["env"], {}).get("env_kwargs")}
        for score in verdicts["scores"]:
            env = score["env"]
            row = rows.setdefault(env, {"refs": by_env[env], "untrained": [], "best": None})
            if folder.name.split("-")[-1] == "300000":
                final = score["final"]["iqm"]
                if row["best"] is None or final > row["best"][0]:
                    row["best"] = (final, f"{score['label']} ({folder.name})")
        for env in {score["env"] for score in verdicts["scores"]}:
            rows[env]["untrained"] += untrained(folder, env, seen)
    for item in args.extra:
        env, learned = item.split("=")
        kwargs = json.loads(args.extra_kwargs)
        rows[env] = {"refs": compute_references(env, kwargs), "untrained": [], "best": (float(learned), "given")}
    print("| env | zero action | random | untrained | scripted controller | best learned final (IQM, 300k) | normalised |")
    print("|---|---|---|---|---|---|---|")
    for env, row in rows.items():
        refs = row["refs"]
        untrained_value = f"{np.mean(np.concatenate(row['untrained'])):.1f}" if row["untrained"] else "n/a"
        best, where = row["best"] if row["best"] else (float("nan"), "none")
        value = normalised(best, refs)
        print(f"| {env} | {refs['zero']['mean']:.1f} | {refs['random']['mean']:.1f} | {untrained_value} | "
              f"{refs['scripted']['mean']:.1f} | {best:.1f} ({where}) | {'n/a' if value is None else f'{value:.2f}'} |")


if __name__ == "__main__":
    main()
