"""The default update's time against another checkout of the library, interleaved.

``python benchmarks/update_vs_checkout.py BASE [--agents 3 9] [--rounds 5] [--updates 300]``

``BASE`` is the root of another checkout (``git worktree add /tmp/base <commit>``). Each round times, for every N,
the base and this checkout one after the other, each in a fresh subprocess with one torch thread: MADDPG with its
defaults but ``learning_starts`` (the buffer filled with 1,000 steps first) on mpe2's spread with N agents
(``max_cycles=100``, one copy), ``updates`` calls of ``train(gradient_steps=1)`` at batch 256 after 20 untimed
ones. Printed per N: the median ms per update of each, and the median of the per-round ratios (base / this: above 1,
this checkout is faster). The order within a round alternates, so drift hits both alike.
"""

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

#: what each subprocess runs, with the checkout's root first on its path
_CHILD = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
import torch as th
th.set_num_threads(1)
from mpe2 import simple_spread_v4
import sb3_marl
from sb3_marl import MADDPG
from sb3_marl.envs import make_vec_env

n_agents, updates = int(sys.argv[2]), int(sys.argv[3])
env = make_vec_env(lambda: simple_spread_v4.parallel_env(N=n_agents, max_cycles=100, continuous_actions=True), seed=0)
model = MADDPG("MlpPolicy", env, learning_starts=1000, batch_size=256, seed=0)
model.learn(1000)
model.train(gradient_steps=20, batch_size=256)
start = time.perf_counter()
for _ in range(updates):
    model.train(gradient_steps=1, batch_size=256)
print(json.dumps({"package": sb3_marl.__file__, "ms": (time.perf_counter() - start) / updates * 1e3}))
"""


def time_update(root: Path, n_agents: int, updates: int) -> float:
    """Milliseconds per update of the checkout at ``root`` (a fresh subprocess)."""
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(root), str(n_agents), str(updates)],
        check=True,
        capture_output=True,
        text=True,
        cwd=root,
    ).stdout
    result = json.loads(out.strip().splitlines()[-1])
    if not Path(result["package"]).resolve().is_relative_to(root):
        raise RuntimeError(f"The subprocess for {root} imported sb3_marl from {result['package']}.")
    return result["ms"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("base", type=Path, help="the other checkout's root")
    parser.add_argument("--agents", type=int, nargs="+", default=[3, 9])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--updates", type=int, default=300)
    args = parser.parse_args()
    here = Path(__file__).resolve().parent.parent
    roots = {"base": args.base.resolve(), "this": here}
    times: dict[int, dict[str, list[float]]] = {n: {"base": [], "this": []} for n in args.agents}
    for round_ in range(args.rounds):
        order = ["base", "this"] if round_ % 2 == 0 else ["this", "base"]
        for n in args.agents:
            for name in order:
                times[n][name].append(time_update(roots[name], n, args.updates))
    print(f"base {roots['base']}, this {roots['this']}; {args.rounds} rounds of {args.updates} updates")
    print("| N | base, ms | this, ms | base / this |")
    print("|---|---|---|---|")
    for n, runs in times.items():
        ratio = statistics.median(b / t for b, t in zip(runs["base"], runs["this"], strict=True))
        print(f"| {n} | {statistics.median(runs['base']):.2f} | {statistics.median(runs['this']):.2f} | {ratio:.3f} |")


if __name__ == "__main__":
    main()
