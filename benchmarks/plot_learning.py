"""Plot the learning curves of ``benchmarks/learning.py`` and print their table.

Usage: ``python benchmarks/plot_learning.py [--results benchmarks/results/learning.jsonl] [--out docs/learning_curve.png]
[--random -69.5 --zero -67.6]`` (the references that ``learning.py`` prints for the same evaluation episodes). The
runs of ``learning.py --discrete`` are titled as such. Results of both precisions (``learning.py --precision``) are
drawn in two colours, and the table ends with each precision's mean final return and the mean of its curves after
the first evaluation.
"""

import argparse
import json
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", default="benchmarks/results/learning.jsonl")
    parser.add_argument("--out", default="docs/learning_curve.png")
    parser.add_argument("--random", type=float, default=None, help="random-policy team return on the same episodes")
    parser.add_argument("--zero", type=float, default=None, help="zero-action team return on the same episodes")
    args = parser.parse_args()
    curves: dict[tuple[str, int], list[tuple[int, float, float]]] = defaultdict(list)
    discrete = False
    with open(args.results) as f:
        for line in f:
            row = json.loads(line)
            curves[(row.get("precision", "fp32"), row["seed"])].append((row["timesteps"], row["mean"], row["wall_s"]))
            discrete = discrete or row.get("discrete", False)
    precisions = sorted({precision for precision, _ in curves})
    fig, ax = plt.subplots(figsize=(7, 4))
    for (precision, seed), points in sorted(curves.items()):
        points.sort()
        label = f"MADDPG {precision} seed {seed}" if len(precisions) > 1 else f"MADDPG seed {seed}"
        style = {"color": f"C{precisions.index(precision)}", "linestyle": ["-", "--", ":", "-."][seed % 4]}
        ax.plot([p[0] for p in points], [p[1] for p in points], label=label, **(style if len(precisions) > 1 else {}))
    for value, name, style in ((args.random, "random policy", ":"), (args.zero, "zero action", "--")):
        if value is not None:
            ax.axhline(value, color="grey", linestyle=style, label=name)
    ax.set_xlabel("env steps")
    ax.set_ylabel("greedy team return (20 episodes)")
    actions = "Discrete(5) actions" if discrete else "continuous actions"
    ax.set_title(f"MADDPG on mpe2 simple_spread_v4 (N=3, 25-step episodes)\n{actions}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print("| precision | seed | final steps | final return | best return | wall time (s) |")
    print("|---|---|---|---|---|---|")
    for (precision, seed), points in sorted(curves.items()):
        last = points[-1]
        print(f"| {precision} | {seed} | {last[0]} | {last[1]:.1f} | {max(p[1] for p in points):.1f} | {last[2]:.0f} |")
    for precision in precisions:
        runs = [points for (p, _), points in curves.items() if p == precision]
        finals = [points[-1][1] for points in runs]
        # the whole curve after the untrained first evaluation: less noisy than one evaluation of 20 episodes
        curves_mean = [sum(p[1] for p in points[1:]) / len(points[1:]) for points in runs]
        print(
            f"{precision}: mean final return {sum(finals) / len(finals):.1f}; the curve's mean after the first "
            f"evaluation, per seed {', '.join(f'{m:.1f}' for m in curves_mean)}, mean "
            f"{sum(curves_mean) / len(curves_mean):.1f} ({len(runs)} seeds)"
        )


if __name__ == "__main__":
    main()
