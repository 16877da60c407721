"""Env steps per second of every scenario with random actions, next to mpe2 at the same number of agents.

One "step" is one ``ParallelEnv.step`` of all agents (predator-prey: 3 predators + the scripted prey, as
mpe2's ``simple_tag_v4`` has 3 adversaries + 1 good agent).  Random actions in ``[0, 1]^5`` are drawn before the
timed loop, so the numbers measure the env (physics, observations, rewards) and not the sampling.  Each run
plays ``--episodes`` 100-step episodes from ``reset(seed=run)``; reported is the median over ``--repeats``
runs.  References: mpe2's ``simple_spread_v4`` (N agents, continuous) for spread, tunnel and simple tunnel,
``simple_tag_v4`` (3 adversaries, 1 good agent, 2 obstacles) for predator-prey; both through mpe2's own
``parallel_env`` (an AEC env behind PettingZoo's conversion wrapper).

Usage: ``python benchmarks/env_throughput.py [--repeats 5] [--episodes 5] [--out benchmarks/results/env_throughput.jsonl]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from collections.abc import Callable

import numpy as np
from mpe2 import simple_spread_v4, simple_tag_v4
from pettingzoo import ParallelEnv

from sb3_marl.envs import make_env
from sb3_marl.envs.registry import SCENARIOS

MAX_CYCLES = 100


def reference(name: str) -> tuple[str, Callable[[], ParallelEnv]]:
    """The mpe2 env with the same number of agents as scenario ``name``."""
    if name == "predator-prey":
        return "simple_tag_v4", lambda: simple_tag_v4.parallel_env(max_cycles=MAX_CYCLES, continuous_actions=True)
    n_agents = len(make_env(name).possible_agents)
    return f"simple_spread_v4 N={n_agents}", lambda: simple_spread_v4.parallel_env(
        N=n_agents, max_cycles=MAX_CYCLES, continuous_actions=True
    )


def steps_per_second(env_fn: Callable[[], ParallelEnv], episodes: int, seed: int) -> float:
    """Time ``episodes`` episodes of random actions; return env steps per second."""
    env = env_fn()
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    agents = list(env.possible_agents)
    plan = [
        [dict(zip(agents, rng.uniform(0.0, 1.0, (len(agents), 5)).astype(np.float32), strict=True)) for _ in range(MAX_CYCLES)]
        for _ in range(episodes)
    ]
    steps = 0
    start = time.perf_counter()
    for episode, actions in enumerate(plan):
        env.reset(seed=seed + episode)
        for step_actions in actions:
            env.step(step_actions)
            steps += 1
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed


def measure(env_fn: Callable[[], ParallelEnv], repeats: int, episodes: int) -> list[float]:
    """``repeats`` runs of :func:`steps_per_second`, seeded ``0, 1, ...``."""
    return [steps_per_second(env_fn, episodes, seed) for seed in range(repeats)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs per env (the median is reported)")
    parser.add_argument("--episodes", type=int, default=5, help="100-step episodes per run")
    parser.add_argument("--envs", nargs="*", default=list(SCENARIOS), help="scenario names")
    parser.add_argument("--out", default=os.path.join("benchmarks", "results", "env_throughput.jsonl"))
    args = parser.parse_args()
    if args.repeats < 1 or args.episodes < 1:
        raise ValueError("--repeats and --episodes must be >= 1")
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    machine = {"python": platform.python_version(), "numpy": np.__version__, "cpu": platform.machine(), "cpus": os.cpu_count()}
    header = f"| {'scenario':<17} | agents | {'steps/s':>8} | {'mpe2 reference':<20} | {'steps/s':>8} | ratio |"
    lines = [header, "|" + "|".join("-" * len(cell) for cell in header.split("|")[1:-1]) + "|"]
    print("\n".join(lines), flush=True)
    with open(args.out, "a") as out:
        for name in args.envs:
            n_agents = len(make_env(name).possible_agents)
            shown = f"{n_agents}+1" if name == "predator-prey" else str(n_agents)  # + the scripted prey
            ours = measure(lambda name=name: make_env(name), args.repeats, args.episodes)
            ref_name, ref_fn = reference(name)
            theirs = measure(ref_fn, args.repeats, args.episodes)
            ours_median, theirs_median = statistics.median(ours), statistics.median(theirs)
            for env_name, kind, runs in [(name, "sb3_marl", ours), (ref_name, "mpe2", theirs)]:
                record = {"env": env_name, "kind": kind, "scenario": name, "agents": n_agents}
                record.update(steps_per_s=statistics.median(runs), runs=runs, episodes=args.episodes, **machine)
                out.write(json.dumps(record) + "\n")
            line = (
                f"| {name:<17} | {shown:>6} | {ours_median:>8.0f} | {ref_name:<20} | {theirs_median:>8.0f} | "
                f"{ours_median / theirs_median:>5.2f} |"
            )
            print(line, flush=True)


if __name__ == "__main__":
    main()
