"""Scores and verdicts: IQM and mean with stratified-bootstrap CIs, probability of improvement (``rliable``).

Per run, two scores from its greedy evaluations (``evaluations.npz``):

- **final**: the mean evaluation return over the last 10% of the budget;
- **curve**: the mean over every evaluation of the budget (the area under the learning curve), which separates
  algorithms by how fast they learn when both reach the same ceiling.

A ``compare`` claim ("x > y on env") is decided on the probability of improvement P(X > Y) over the seeds and its
95% bootstrap interval: **confirmed** when the interval lies above 0.5 (no difference) in the claim's direction,
**refuted** when it lies on the other side, **inconclusive** otherwise. A ``trend`` claim ("x's advantage over y
grows along envs") is decided on the slope of P(X > Y) against the envs' order, with a bootstrap interval over the
seeds of every env: confirmed above 0, refuted below, inconclusive when it holds 0. P(X > Y) is scale-free, so envs
whose returns have other scales (3, 6 or 9 agents) can be set side by side.
"""

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rliable import library as rly
from rliable import metrics

#: the share of the budget whose evaluations make the final score
FINAL_SHARE = 0.1


@dataclass(frozen=True)
class Curve:
    """One run's greedy evaluations: env steps and the mean return at each."""

    steps: np.ndarray
    returns: np.ndarray
    episodes: np.ndarray  # (n_evals, n_episodes) the returns of every evaluation episode

    def final(self, n_timesteps: int) -> float:
        """The mean evaluation return over the last 10% of the budget (the last evaluation if none falls there)."""
        last = self.steps >= (1.0 - FINAL_SHARE) * n_timesteps
        return float(self.returns[last].mean() if last.any() else self.returns[-1])

    def area(self) -> float:
        """The mean over every evaluation (the area under the learning curve, per step)."""
        return float(self.returns.mean())


def load_curve(run_folder: Path) -> Curve:
    """The evaluations of a run written by ``python -m sb3_marl.train`` (``evaluations.npz``)."""
    with np.load(run_folder / "evaluations.npz") as saved:
        episodes = np.asarray(saved["results"], dtype=np.float64)
        return Curve(np.asarray(saved["timesteps"]), episodes.mean(axis=1), episodes)


def score(curve: Curve, kind: str, n_timesteps: int) -> float:
    """:param kind: ``"final"`` or ``"curve"``"""
    return curve.final(n_timesteps) if kind == "final" else curve.area()


def interval_estimates(scores: dict[str, np.ndarray], reps: int = 2000, seed: int = 0) -> dict[str, dict[str, Any]]:
    """
    IQM and mean of each label's scores over seeds, with 95% stratified-bootstrap intervals (rliable).

    :param scores: label -> (n_seeds,) scores
    :return: label -> ``{"iqm": x, "iqm_ci": [lo, hi], "mean": x, "mean_ci": [lo, hi]}``
    """
    np.random.seed(seed)  # rliable's bootstrap draws from numpy's global generator

    def aggregate(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)])

    points, intervals = rly.get_interval_estimates({k: v[:, None] for k, v in scores.items()}, aggregate, reps=reps)
    return {
        label: {
            "iqm": float(points[label][0]),
            "iqm_ci": [float(intervals[label][0, 0]), float(intervals[label][1, 0])],
            "mean": float(points[label][1]),
            "mean_ci": [float(intervals[label][0, 1]), float(intervals[label][1, 1])],
        }
        for label in scores
    }


def probability_of_improvement(x: np.ndarray, y: np.ndarray, reps: int = 2000, seed: int = 0) -> tuple[float, list[float]]:
    """
    P(X > Y) over the seeds (ties count half) with its 95% bootstrap interval (rliable).

    :param x: (n_x,) scores of X
    :param y: (n_y,) scores of Y
    :return: the estimate and ``[lo, hi]``
    """
    np.random.seed(seed)
    points, intervals = rly.get_interval_estimates(
        {"x,y": (x[:, None], y[:, None])}, metrics.probability_of_improvement, reps=reps
    )
    interval = np.asarray(intervals["x,y"]).ravel()
    return float(np.asarray(points["x,y"]).ravel()[0]), [float(interval[0]), float(interval[1])]


def _p_improvement(x: np.ndarray, y: np.ndarray) -> float:
    greater = (x[:, None] > y[None, :]).mean()
    ties = (x[:, None] == y[None, :]).mean()
    return float(greater + 0.5 * ties)


def trend_of_improvement(
    pairs: list[tuple[np.ndarray, np.ndarray]], reps: int = 2000, seed: int = 0
) -> tuple[float, list[float], list[float]]:
    """
    The slope of P(X > Y) along the envs (fitted against 0, 1, 2, ...), with a 95% bootstrap interval: each
    replicate resamples the seeds of X and of Y within every env.

    :param pairs: per env, (X's scores, Y's scores)
    :return: the slope, ``[lo, hi]``, and P(X > Y) per env
    """
    rng = np.random.default_rng(seed)
    order = np.arange(len(pairs), dtype=np.float64)
    per_env = [_p_improvement(x, y) for x, y in pairs]
    slope = float(np.polyfit(order, per_env, 1)[0])
    replicates = np.empty(reps)
    for r in range(reps):
        sampled = [_p_improvement(rng.choice(x, len(x)), rng.choice(y, len(y))) for x, y in pairs]
        replicates[r] = np.polyfit(order, sampled, 1)[0]
    low, high = np.percentile(replicates, [2.5, 97.5])
    return slope, [float(low), float(high)], per_env


def verdict(interval: list[float], no_difference: float, direction: str) -> str:
    """``"confirmed"`` when the interval excludes ``no_difference`` in the claim's direction, ``"refuted"`` when on
    the other side, else ``"inconclusive"``."""
    low, high = interval
    above, below = low > no_difference, high < no_difference
    if direction == "<":
        above, below = below, above
    return "confirmed" if above else "refuted" if below else "inconclusive"
