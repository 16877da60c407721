"""A study's report: the verdict per claim (markdown), the figure (IQM curves with CI bands) and the raw results.

``report`` writes into the study's folder:

- ``report.md``: the budget it saw, the runs it used, each cell's final and curve scores (IQM and mean over its
  seeds, with 95% stratified-bootstrap intervals), and per claim the verdict on each score (final and curve), with
  P(X > Y) and its interval, the IQM of X and of Y with theirs, and a note where the two scores disagree;
- ``<name>.png``: one panel per env, per cell the IQM of the evaluation return over seeds against env steps with its
  95% stratified-bootstrap band (rliable);
- ``results.json``: the raw evaluations in marl-eval's layout, ``{"sb3_marl": {env: {label: {"seed_<s>":
  {"step_<k>": {"step_count": steps, "return": [episode returns]}}}}}}``, and ``verdicts.json``.

Only finished runs count; a claim whose cells have fewer than 2 finished seeds each is ``inconclusive`` (no runs).
"""

import json
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from rliable import library as rly
from rliable import metrics

from sb3_marl.study.runner import MAX_RETRIES, task_state, tasks
from sb3_marl.study.spec import Claim, Study
from sb3_marl.study.stats import (
    Curve,
    interval_estimates,
    load_curve,
    probability_of_improvement,
    score,
    trend_of_improvement,
    verdict,
)

SCORES = ("final", "curve")


def finished_curves(study: Study, folder: Path) -> dict[tuple[str, str], dict[int, Curve]]:
    """(label, env) -> seed -> curve, for every finished run."""
    curves: dict[tuple[str, str], dict[int, Curve]] = {}
    for task in tasks(study, folder):
        if task_state(task, MAX_RETRIES) == "done":
            curves.setdefault((task.cell.label, task.cell.env), {})[task.seed] = load_curve(task.run_folder)
    return curves


def _scores(curves: dict[int, Curve], kind: str, n_timesteps: int) -> np.ndarray:
    return np.array([score(curve, kind, n_timesteps) for _, curve in sorted(curves.items())])


def decide(claim: Claim, study: Study, curves: dict[tuple[str, str], dict[int, Curve]], reps: int = 2000) -> dict[str, Any]:
    """The claim's verdict on each score, with the numbers."""
    result: dict[str, Any] = {"id": claim.id, "finding": claim.finding, "text": claim.text, "type": claim.type,
                              "x": claim.x, "y": claim.y, "envs": list(claim.envs), "direction": claim.direction}
    enough = all(len(curves.get((label, env), {})) >= 2 for label in (claim.x, claim.y) for env in claim.envs)
    for kind in SCORES:
        if not enough:
            result[kind] = {"verdict": "inconclusive", "why": "fewer than 2 finished seeds per cell"}
            continue
        pairs = [(_scores(curves[(claim.x, env)], kind, study.n_timesteps),
                  _scores(curves[(claim.y, env)], kind, study.n_timesteps)) for env in claim.envs]
        if claim.type == "compare":
            x, y = pairs[0]
            p, p_ci = probability_of_improvement(x, y, reps)
            estimates = interval_estimates({"x": x, "y": y}, reps)
            result[kind] = {"verdict": verdict(p_ci, 0.5, claim.direction), "p_improvement": p, "p_ci": p_ci,
                            "x": estimates["x"], "y": estimates["y"], "seeds": [len(x), len(y)]}
        else:
            slope, slope_ci, per_env = trend_of_improvement(pairs, reps)
            result[kind] = {"verdict": verdict(slope_ci, 0.0, claim.direction), "slope": slope, "slope_ci": slope_ci,
                            "p_improvement_per_env": per_env, "seeds": [[len(x), len(y)] for x, y in pairs]}
    verdicts = {result[kind]["verdict"] for kind in SCORES}
    result["scores_disagree"] = len(verdicts) > 1
    return result


def cell_scores(study: Study, curves: dict[tuple[str, str], dict[int, Curve]], reps: int = 2000) -> list[dict[str, Any]]:
    """
    Each cell's final and curve scores over its finished seeds: IQM and mean with 95% stratified-bootstrap intervals.

    :return: one ``{"label", "env", "seeds", "final": {...}, "curve": {...}}`` per cell with a finished run, in the
        study's order; each score's dict also holds ``per_seed``, the score of each seed in ``seeds``'s order
    """
    rows = []
    for cell in study.cells:
        runs = curves.get((cell.label, cell.env), {})
        if not runs:
            continue
        row: dict[str, Any] = {"label": cell.label, "env": cell.env, "seeds": sorted(runs)}
        for kind in SCORES:
            per_seed = _scores(runs, kind, study.n_timesteps)
            row[kind] = interval_estimates({"x": per_seed}, reps)["x"] | {"per_seed": per_seed.tolist()}
        rows.append(row)
    return rows


def _fmt(interval: list[float]) -> str:
    return f"[{interval[0]:.2f}, {interval[1]:.2f}]"


def markdown(study: Study, decided: list[dict[str, Any]], runs: dict[str, str], scores: list[dict[str, Any]]) -> str:
    """The report's text."""
    done = sum(state == "done" for state in runs.values())
    lines = [
        f"# Study {study.name}: verdicts",
        "",
        study.description,
        "",
        f"Budget: {study.n_timesteps:,} env steps per run, learning_starts {study.learning_starts:,}, seeds "
        f"{list(study.seeds)}, greedy evaluation every {study.eval_freq:,} steps over {study.eval_episodes} episodes. "
        f"Finished runs: {done} of {len(runs)}.",
        "",
        "Scores: *final* = mean evaluation return over the last 10% of the budget; *curve* = mean over every "
        "evaluation (area under the learning curve). Verdicts from P(X > Y) over seeds with a 95% bootstrap interval "
        "(trend claims: the slope of P(X > Y) along the envs): confirmed / refuted when the interval excludes no "
        "difference, inconclusive otherwise.",
        "",
        "| cell | env | seeds | final IQM [95% CI] | final mean [95% CI] | curve IQM [95% CI] | curve mean [95% CI] |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in scores:
        estimates = [f"{row[kind][stat]:.1f} {_fmt(row[kind][stat + '_ci'])}" for kind in SCORES for stat in ("iqm", "mean")]
        lines.append(f"| {row['label']} | {row['env']} | {len(row['seeds'])} | {' | '.join(estimates)} |")
    lines += ["", "Each seed's score (seeds in the order listed):", "", "| cell | env | seeds | final | curve |",
              "|---|---|---|---|---|"]
    for row in scores:
        per_seed = [", ".join(f"{value:.1f}" for value in row[kind]["per_seed"]) for kind in SCORES]
        lines.append(f"| {row['label']} | {row['env']} | {', '.join(map(str, row['seeds']))} | {' | '.join(per_seed)} |")
    lines += [
        "",
        "| claim | finding | on | score | verdict | P(X>Y) or slope [95% CI] | IQM X [CI] | IQM Y [CI] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for result in decided:
        relation = f"{result['x']} {result['direction']} {result['y']}"
        where = ", ".join(result["envs"]) if result["type"] == "compare" else "trend along " + " → ".join(result["envs"])
        for kind in SCORES:
            entry = result[kind]
            if "why" in entry:
                numbers, iqm_x, iqm_y = entry["why"], "", ""
            elif result["type"] == "compare":
                numbers = f"{entry['p_improvement']:.2f} {_fmt(entry['p_ci'])}"
                iqm_x = f"{entry['x']['iqm']:.1f} {_fmt(entry['x']['iqm_ci'])}"
                iqm_y = f"{entry['y']['iqm']:.1f} {_fmt(entry['y']['iqm_ci'])}"
            else:
                per_env = ", ".join(f"{p:.2f}" for p in entry["p_improvement_per_env"])
                numbers, iqm_x, iqm_y = f"{entry['slope']:.2f} {_fmt(entry['slope_ci'])} (P: {per_env})", "", ""
            lines.append(f"| {result['id']}: {relation} | {result['finding'] or ''} | {where} | {kind} | "
                         f"**{entry['verdict']}** | {numbers} | {iqm_x} | {iqm_y} |")
    if len(study.seeds) < 5:
        lines += ["", f"With {len(study.seeds)} seeds per cell the bootstrap intervals are crude (a resample of 2 seeds "
                  "has few distinct values); read the verdicts as a preview."]
    disagree = [result["id"] for result in decided if result["scores_disagree"]]
    if disagree:
        lines += ["", f"The final and curve scores disagree on: {', '.join(disagree)}."]
    missing = sorted(run for run, state in runs.items() if state != "done")
    if missing:
        lines += ["", f"Not finished (not counted): {', '.join(missing)}."]
    return "\n".join(lines) + "\n"


def iqm_curves(curves: dict[int, Curve], reps: int = 500) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Env steps, the IQM over seeds at each and its 95% stratified-bootstrap band (rliable)."""
    length = min(len(curve.returns) for curve in curves.values())
    steps = next(iter(curves.values())).steps[:length]
    returns = np.stack([curve.returns[:length] for _, curve in sorted(curves.items())])[:, None, :]  # (seeds, 1, k)

    def iqm_per_step(scores: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(scores[..., k]) for k in range(scores.shape[-1])])

    np.random.seed(0)
    points, intervals = rly.get_interval_estimates({"c": returns}, iqm_per_step, reps=reps)
    return steps, points["c"], intervals["c"]


def figure(study: Study, curves: dict[tuple[str, str], dict[int, Curve]], path: Path) -> None:
    """One panel per env: per cell the IQM evaluation return over seeds and its 95% band."""
    envs = list(dict.fromkeys(cell.env for cell in study.cells))
    fig = Figure(figsize=(5 * len(envs), 3.8), layout="constrained")
    for ax, env in zip(fig.subplots(1, len(envs), squeeze=False)[0], envs, strict=True):
        drawn = [cell for cell in study.cells if cell.env == env and curves.get((cell.label, env))]
        for cell in drawn:
            steps, iqm, band = iqm_curves(curves[(cell.label, env)])
            (line,) = ax.plot(steps, iqm, label=f"{cell.label} ({len(curves[(cell.label, env)])} seeds)")
            ax.fill_between(steps, band[0], band[1], color=line.get_color(), alpha=0.2)
        ax.set_title(env)
        ax.set_xlabel("env steps")
        ax.set_ylabel("evaluation return (IQM, 95% CI)")
        if drawn:
            ax.legend(fontsize=8)
        else:  # a study still running: say so rather than leave a blank panel
            ax.text(0.5, 0.5, "no finished run yet", transform=ax.transAxes, ha="center", va="center")
    fig.suptitle(f"{study.name} at {study.n_timesteps:,} steps")
    fig.savefig(path, dpi=100)


def marl_eval_json(curves: dict[tuple[str, str], dict[int, Curve]]) -> dict[str, Any]:
    """The raw evaluations in marl-eval's layout (``{env: {task: {algo: {run: {step_k: ...}}}}}``)."""
    tasks_: dict[str, Any] = {}
    for (label, env), runs in curves.items():
        algo = tasks_.setdefault(env, {}).setdefault(label, {})
        for seed, curve in sorted(runs.items()):
            algo[f"seed_{seed}"] = {
                f"step_{k}": {"step_count": int(step), "return": [float(r) for r in curve.episodes[k]]}
                for k, step in enumerate(curve.steps)
            }
    return {"sb3_marl": tasks_}


def write_report(study: Study, folder: Path, reps: int = 2000) -> dict[str, Path]:
    """
    Write ``report.md``, ``<name>.png``, ``results.json`` and ``verdicts.json`` into the study's folder.

    :return: the paths written
    """
    curves = finished_curves(study, folder)
    runs = {f"{task.cell.key}/seed_{task.seed}": task_state(task) for task in tasks(study, folder)}
    decided = [decide(claim, study, curves, reps) for claim in study.claims]
    scores = cell_scores(study, curves, reps)
    paths = {"report": folder / "report.md", "figure": folder / f"{study.name}.png",
             "results": folder / "results.json", "verdicts": folder / "verdicts.json"}
    paths["report"].write_text(markdown(study, decided, runs, scores))
    figure(study, curves, paths["figure"])
    paths["results"].write_text(json.dumps(marl_eval_json(curves)))
    verdicts = {"budget": study.budget, "scores": scores, "claims": decided}
    paths["verdicts"].write_text(json.dumps(verdicts, indent=1) + "\n")
    return paths
