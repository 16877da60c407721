"""A pilot's table: each candidate's normalised final per env and seed, and their mean, the score a pilot chooses by.

``python benchmarks/pilot_table.py results/learn-pilot-100000``

A candidate is a cell label (one per setting, on every env of the study). Per run: the *untrained* score (the mean
greedy evaluation before the first update, steps <= ``learning_starts``), the *final* one (the mean over the last
10% of the budget, as the report's) and the final normalised by the env's references (0: standing still, 1: the
scripted controller; ``<folder>/references.json``, computed once if missing). Printed as a markdown table, best
mean first; a candidate with runs missing is listed with what it has and marked so. Reads the committed
evaluations only.
"""

import argparse
from pathlib import Path

import numpy as np

from sb3_marl.study.references import normalised, study_references
from sb3_marl.study.report import finished_curves
from sb3_marl.study.runner import folder_study


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="a pilot study's results, with its study.json")
    args = parser.parse_args()
    study = folder_study(args.folder, None, None)
    curves = finished_curves(study, args.folder)
    references = study_references(study, args.folder)
    envs = list(dict.fromkeys(cell.env for cell in study.cells))
    rows = []
    for label in dict.fromkeys(cell.label for cell in study.cells):
        algo = next(cell.algo for cell in study.cells if cell.label == label)
        finals, parts, complete = [], [], True
        for env in envs:
            runs = curves.get((label, env), {})
            complete &= len(runs) == len(study.seeds)
            seeds = sorted(runs)
            untrained = [runs[s].returns[runs[s].steps <= study.learning_starts].mean() for s in seeds]
            final = [runs[s].final(study.n_timesteps) for s in seeds]
            norm = [normalised(value, references[env]) for value in final]
            finals += [value for value in norm if value is not None]
            parts.append(
                " / ".join(f"{u:,.0f} → {f:,.0f} ({n:+.2f})" for u, f, n in zip(untrained, final, norm, strict=True))
                or "not run"
            )
        mean = float(np.mean(finals)) if finals else float("nan")
        rows.append((mean, label, algo, parts, complete))
    print(f"{study.name}: {study.n_timesteps:,} steps, seeds {study.seeds}; untrained → final (normalised final)")
    print()
    print("| candidate | algorithm | " + " | ".join(f"{env}, seeds {' / '.join(map(str, study.seeds))}" for env in envs)
          + " | mean normalised final |")
    print("|---|---|" + "---|" * len(envs) + "---|")
    for mean, label, algo, parts, complete in sorted(rows, key=lambda row: -row[0] if np.isfinite(row[0]) else np.inf):
        shown = f"{mean:+.2f}" if complete else (f"({mean:+.2f}, runs missing)" if np.isfinite(mean) else "not run")
        print(f"| {label} | {algo} | " + " | ".join(parts) + f" | {shown} |")


if __name__ == "__main__":
    main()
