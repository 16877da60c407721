"""Plot the learning curves of ``benchmarks/learning.py`` and print their table.

Usage: ``python benchmarks/plot_learning.py [--results benchmarks/results/learning.jsonl] [--out docs/learning_curve.png]
[--random -69.5 --zero -67.6]`` (the references that ``learning.py`` prints for the same evaluation episodes). The
runs of ``learning.py --discrete`` are titled as such.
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
    curves: dict[int, list[tuple[int, float, float]]] = defaultdict(list)
    discrete = False
    with open(args.results) as f:
        for line in f:
            row = json.loads(line)
            curves[row["seed"]].append((row["timesteps"], row["mean"], row["wall_s"]))
            discrete = discrete or row.get("discrete", False)
    fig, ax = plt.subplots(figsize=(7, 4))
    for seed, points in sorted(curves.items()):
        points.sort()
        ax.plot([p[0] for p in points], [p[1] for p in points], label=f"MADDPG seed {seed}")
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
    print("| seed | final steps | final return | best return | wall time (s) |")
    print("|---|---|---|---|---|")
    for seed, points in sorted(curves.items()):
        last = points[-1]
        print(f"| {seed} | {last[0]} | {last[1]:.1f} | {max(p[1] for p in points):.1f} | {last[2]:.0f} |")


if __name__ == "__main__":
    main()
