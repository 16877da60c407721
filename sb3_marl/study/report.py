"""A study's report: the verdict per claim (markdown), the figure (IQM curves with CI bands) and the raw results.

``report`` writes into the study's folder:

- ``report.md``: the budget it saw, the runs it used, each env's references (zero action, random actions, scripted
  controller; :mod:`sb3_marl.study.references`), each cell's final and curve scores (IQM and mean over its seeds,
  with 95% stratified-bootstrap intervals, and the IQMs normalised by the references), and per claim the verdict on
  each score (final and curve), with P(X > Y) and its interval, the IQM of X and of Y with theirs, the two cells'
  normalised final IQMs, and a note where the two scores disagree;
- ``<name>.png``: one panel per env, per cell the IQM of the evaluation return over seeds against env steps with its
  95% stratified-bootstrap band (rliable), and the references as labelled horizontal lines;
- ``results.json``: the raw evaluations in marl-eval's layout, ``{"sb3_marl": {env: {label: {"seed_<s>":
  {"step_<k>": {"step_count": steps, "return": [episode returns]}}}}}}``, with the references beside them in the
  same layout as an environment of their own, ``{"sb3_marl_references": {env: {"zero" | "random" | "scripted":
  {"seed_<first seed>": {"step_0": {"step_count": 0, "return": [episode returns]}}}}}}``, so that marl-eval (or
  any tool) can normalise with them; and ``verdicts.json``.

Only finished runs count; a claim whose cells have fewer than 2 finished seeds each is ``inconclusive`` (no runs).
"""

import json
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from rliable import library as rly
from rliable import metrics

from sb3_marl.study.references import KINDS, normalised, study_references
from sb3_marl.study.runner import DONE, MAX_RETRIES, Task, task_state, tasks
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


def finished_tasks(study: Study, folder: Path) -> list[Task]:
    """The study's finished runs (``DONE``), in the order of :func:`~sb3_marl.study.runner.tasks`."""
    return [task for task in tasks(study, folder) if task_state(task, MAX_RETRIES) == DONE]


def finished_curves(study: Study, folder: Path) -> dict[tuple[str, str], dict[int, Curve]]:
    """(label, env) -> seed -> curve, for every finished run."""
    curves: dict[tuple[str, str], dict[int, Curve]] = {}
    for task in finished_tasks(study, folder):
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


def cell_scores(study: Study, curves: dict[tuple[str, str], dict[int, Curve]], reps: int = 2000,
                references: dict[str, dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """
    Each cell's final and curve scores over its finished seeds: IQM and mean with 95% stratified-bootstrap intervals.

    :param references: env -> its references (:func:`~sb3_marl.study.references.study_references`), for the
        normalised IQMs
    :return: one ``{"label", "env", "seeds", "final": {...}, "curve": {...}}`` per cell with a finished run, in the
        study's order; each score's dict also holds ``per_seed``, the score of each seed in ``seeds``'s order, and
        ``iqm_normalised`` (None without references or a controller)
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
            row[kind]["iqm_normalised"] = normalised(row[kind]["iqm"], (references or {}).get(cell.env))
        rows.append(row)
    return rows


def _fmt(interval: list[float]) -> str:
    return f"[{interval[0]:.2f}, {interval[1]:.2f}]"


def _norm(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def normalised_finals(result: dict[str, Any], scores: list[dict[str, Any]]) -> str:
    """A claim's two cells' normalised final IQMs, X's then Y's (``0.05 / 0.11``), per env where it has several."""
    finals = {(row["label"], row["env"]): row["final"].get("iqm_normalised") for row in scores}
    parts = []
    for env in result["envs"]:
        if (result["x"], env) not in finals or (result["y"], env) not in finals:
            continue
        pair = f"{_norm(finals[(result['x'], env)])} / {_norm(finals[(result['y'], env)])}"
        parts.append(pair if len(result["envs"]) == 1 else f"{env} {pair}")
    return "; ".join(parts)


def markdown(study: Study, decided: list[dict[str, Any]], runs: dict[str, str], scores: list[dict[str, Any]],
             references: dict[str, dict[str, Any]] | None = None) -> str:
    """The report's text."""
    done = sum(state == DONE for state in runs.values())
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
    ]
    if references:
        lines += [
            "References (the env's episode return over seeded episodes, as the cells' evaluations: the team return, or the "
            "mean over agents for `mamujoco:` tasks; the scripted controller of `sb3_marl.envs.scripted_policy`):",
            "",
            "| env | episodes | zero action | random actions | scripted controller |",
            "|---|---|---|---|---|",
        ]
        for env, entry in references.items():
            values = [f"{entry[kind]['mean']:.1f} ± {entry[kind]['std']:.1f}" if entry.get(kind) else "none"
                      for kind in KINDS]
            lines.append(f"| {env} | {entry['episodes']} | {' | '.join(values)} |")
        lines += ["", "*Normalised* = (R - R_zero) / (R_scripted - R_zero): 0 is standing still, 1 the scripted "
                  "controller, below 0 worse than standing still.", ""]
    lines += [
        "| cell | env | seeds | final IQM [95% CI] | final mean [95% CI] | curve IQM [95% CI] | curve mean [95% CI] "
        "| final IQM normalised | curve IQM normalised |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in scores:
        estimates = [f"{row[kind][stat]:.1f} {_fmt(row[kind][stat + '_ci'])}" for kind in SCORES for stat in ("iqm", "mean")]
        estimates += [_norm(row[kind].get("iqm_normalised")) for kind in SCORES]
        lines.append(f"| {row['label']} | {row['env']} | {len(row['seeds'])} | {' | '.join(estimates)} |")
    lines += ["", "Each seed's score (seeds in the order listed):", "", "| cell | env | seeds | final | curve |",
              "|---|---|---|---|---|"]
    for row in scores:
        per_seed = [", ".join(f"{value:.1f}" for value in row[kind]["per_seed"]) for kind in SCORES]
        lines.append(f"| {row['label']} | {row['env']} | {', '.join(map(str, row['seeds']))} | {' | '.join(per_seed)} |")
    if decided:
        lines += [
            "",
            "| claim | finding | on | score | verdict | P(X>Y) or slope [95% CI] | IQM X [CI] | IQM Y [CI] "
            "| normalised final X / Y |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
    else:
        # a report on some cells (--cells) keeps only the claims those cells decide: say so, not an empty table
        lines += ["", "No claim of the study has both its cells among these, so this report has no verdict."]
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
                         f"**{entry['verdict']}** | {numbers} | {iqm_x} | {iqm_y} | {normalised_finals(result, scores)} |")
    if len(study.seeds) < 5:
        preview = "verdicts" if decided else "intervals"
        lines += ["", f"With {len(study.seeds)} seeds per cell the bootstrap intervals are crude (a resample of "
                  f"{len(study.seeds)} seeds has few distinct values); read the {preview} as a preview."]
    disagree = [result["id"] for result in decided if result["scores_disagree"]]
    if disagree:
        lines += ["", f"The final and curve scores disagree on: {', '.join(disagree)}."]
    missing = sorted(run for run, state in runs.items() if state != DONE)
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


#: how each reference is drawn: label, line style, colour
REFERENCE_STYLE = {"zero": ("zero action", "--", "0.35"), "random": ("random", ":", "0.55"),
                   "scripted": ("scripted controller", "-.", "tab:green")}


def figure(study: Study, curves: dict[tuple[str, str], dict[int, Curve]], path: Path,
           references: dict[str, dict[str, Any]] | None = None) -> Figure:
    """
    One panel per env: per cell the IQM evaluation return over seeds and its 95% band, and the references.

    :return: the figure, also saved at ``path``
    """
    envs = list(dict.fromkeys(cell.env for cell in study.cells))
    fig = Figure(figsize=(5 * len(envs), 3.8), layout="constrained")
    for ax, env in zip(fig.subplots(1, len(envs), squeeze=False)[0], envs, strict=True):
        drawn = [cell for cell in study.cells if cell.env == env and curves.get((cell.label, env))]
        for cell in drawn:
            steps, iqm, band = iqm_curves(curves[(cell.label, env)])
            (line,) = ax.plot(steps, iqm, label=f"{cell.label} ({len(curves[(cell.label, env)])} seeds)")
            ax.fill_between(steps, band[0], band[1], color=line.get_color(), alpha=0.2)
        for kind, (label, style, color) in REFERENCE_STYLE.items():
            entry = (references or {}).get(env, {}).get(kind)
            if entry:
                ax.axhline(entry["mean"], linestyle=style, color=color, linewidth=1.2, label=f"{label} ({entry['mean']:.0f})")
        ax.set_title(env)
        ax.set_xlabel("env steps")
        ax.set_ylabel("evaluation return (IQM, 95% CI)")
        if drawn or references:
            ax.legend(fontsize=7)
        else:  # a study still running: say so rather than leave a blank panel
            ax.text(0.5, 0.5, "no finished run yet", transform=ax.transAxes, ha="center", va="center")
    fig.suptitle(f"{study.name} at {study.n_timesteps:,} steps")
    fig.savefig(path, dpi=100)
    return fig


def marl_eval_json(curves: dict[tuple[str, str], dict[int, Curve]],
                   references: dict[str, dict[str, Any]] | None = None) -> dict[str, Any]:
    """
    The raw evaluations in marl-eval's layout (``{env: {task: {algo: {run: {step_k: ...}}}}}``), and the references
    as the environment ``sb3_marl_references`` (see the module docstring).
    """
    tasks_: dict[str, Any] = {}
    for (label, env), runs in curves.items():
        algo = tasks_.setdefault(env, {}).setdefault(label, {})
        for seed, curve in sorted(runs.items()):
            algo[f"seed_{seed}"] = {
                f"step_{k}": {"step_count": int(step), "return": [float(r) for r in curve.episodes[k]]}
                for k, step in enumerate(curve.steps)
            }
    result: dict[str, Any] = {"sb3_marl": tasks_}
    if references:
        result["sb3_marl_references"] = {
            env: {kind: {f"seed_{entry['seed']}": {"step_0": {"step_count": 0, "return": entry[kind]["returns"]}}}
                  for kind in KINDS if entry.get(kind)}
            for env, entry in references.items()
        }
    return result


def write_report(study: Study, folder: Path, reps: int = 2000) -> dict[str, Path]:
    """
    Write ``report.md``, ``<name>.png``, ``results.json`` and ``verdicts.json`` into the study's folder (and
    ``references.json``, the references' cache, where it lacks an env's).

    :return: the paths written
    """
    curves = finished_curves(study, folder)
    runs = {f"{task.cell.key}/seed_{task.seed}": task_state(task) for task in tasks(study, folder)}
    decided = [decide(claim, study, curves, reps) for claim in study.claims]
    references = study_references(study, folder)
    scores = cell_scores(study, curves, reps, references)
    paths = {"report": folder / "report.md", "figure": folder / f"{study.name}.png",
             "results": folder / "results.json", "verdicts": folder / "verdicts.json"}
    paths["report"].write_text(markdown(study, decided, runs, scores, references))
    figure(study, curves, paths["figure"], references)
    paths["results"].write_text(json.dumps(marl_eval_json(curves, references)))
    summary = {env: {"env_kwargs": entry["env_kwargs"], "episodes": entry["episodes"],
                     **{kind: None if entry.get(kind) is None else entry[kind]["mean"] for kind in KINDS}}
               for env, entry in references.items()}
    for result in decided:
        result["normalised_final"] = {
            label: {env: row["final"]["iqm_normalised"] for row in scores for env in result["envs"]
                    if row["label"] == label and row["env"] == env}
            for label in (result["x"], result["y"])
        }
    verdicts = {"budget": study.budget, "references": summary, "scores": scores, "claims": decided}
    paths["verdicts"].write_text(json.dumps(verdicts, indent=1) + "\n")
    return paths
