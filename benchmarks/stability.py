"""Do the stabilisers hold training together? MADDPG on spread-6a and FACMAC on predator-prey, early in training.

At the paper's settings MADDPG on spread-6a saturates its actions and drives the agents out of the arena, and
FACMAC's utilities on predator-prey go dead (docs/benchmarks.md, "Stability"). Each case below trains one run
from the zoo's hyperparameter entry (the paper's tables, or the reference set ``-conf reference``) with one
change, and at 20k, 30k and 40k env steps measures:

- the greedy team return over the same 10 episodes (an env seeded 10,000 at every evaluation), in the units of
  docs/reproduction.md, and the untrained policy's on the same episodes;
- the action saturation: the share of the greedy actions' entries within 5% of the half-range of their bound
  (``|a| >= 0.95`` scaled), on 2,048 replay states (drawn with the script's own generator, not the model's);
- FACMAC: the utilities' spread, the standard deviation of Q_a(o_a, pi_a(o_a)) across those states averaged over
  the agents, and the mean |dQ_a/du_a| (both 0 when the utilities are dead).

Every case uses ``learning_starts`` 15,000, as the studies do (the reference set's own is 25,600 for MADDPG).

Usage::

    python benchmarks/stability.py run --workers 2 --seed 0 --out stability.jsonl   # every case, 2 at a time
    python benchmarks/stability.py run --case maddpg-paper --seed 0 --out stability.jsonl
    python benchmarks/stability.py table stability.jsonl                              # the markdown table
"""

import argparse
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
import yaml
from stable_baselines3.common.callbacks import BaseCallback

from sb3_marl import FACMAC, MADDPG, evaluate_policy
from sb3_marl.envs import make_vec_env
from sb3_marl.zoo.rl_zoo3_compat import hyperparameter_file

STEPS, CHECKS, LEARNING_STARTS = 40_000, (20_000, 30_000, 40_000), 15_000
EVAL_SEED, EVAL_EPISODES, REPLAY_STATES = 10_000, 10, 2048

#: case -> (algorithm, env, hyperparameter set (None: the paper's), the change to its entry)
CASES: dict[str, tuple[str, str, str | None, dict[str, Any]]] = {
    "maddpg-paper": ("maddpg", "spread-6a", None, {}),
    "maddpg-batch-256": ("maddpg", "spread-6a", None, {"batch_size": 256}),
    "maddpg-critic-lr-1e-3": ("maddpg", "spread-6a", None, {"critic_learning_rate": 1e-3}),
    "maddpg-max-grad-norm-0.5": ("maddpg", "spread-6a", None, {"max_grad_norm": 0.5}),
    "maddpg-action-reg-1e-3": ("maddpg", "spread-6a", None, {"action_reg_coef": 1e-3}),
    "maddpg-reference": ("maddpg", "spread-6a", "reference", {}),
    "facmac-paper": ("facmac", "predator-prey", None, {}),
    "facmac-reference": ("facmac", "predator-prey", "reference", {}),
}
ALGOS = {"maddpg": MADDPG, "facmac": FACMAC}


def entry(algo: str, env: str, conf: str | None, change: dict[str, Any]) -> dict[str, Any]:
    """The zoo's hyperparameters of ``env`` in the set, with the change and the studies' warm-up."""
    with open(hyperparameter_file(algo, conf)) as file:
        params = dict(yaml.safe_load(file)[env])
    for key in ("n_timesteps", "policy"):
        params.pop(key)
    if isinstance(params.get("policy_kwargs"), str):
        params["policy_kwargs"] = eval(params["policy_kwargs"])  # the zoo's own form, "dict(...)"
    return {**params, "learning_starts": LEARNING_STARTS, **change}


class Probe:
    """The measurements of one check (see the module's docstring)."""

    def __init__(self, model, env: str, env_kwargs: dict[str, Any]):
        self.model, self.env, self.env_kwargs = model, env, env_kwargs
        self.rng = np.random.default_rng(0)

    def greedy_return(self) -> float:
        env = make_vec_env(self.env, n_copies=1, seed=EVAL_SEED, env_kwargs=self.env_kwargs)
        mean, _ = evaluate_policy(self.model, env, n_eval_episodes=EVAL_EPISODES, deterministic=True)
        return float(mean)

    def replay_observations(self) -> th.Tensor:
        buffer = self.model.replay_buffer
        rows = buffer.buffer_size if buffer.full else buffer.pos
        index = self.rng.integers(0, rows, REPLAY_STATES)
        obs = np.asarray(buffer.observations[index, 0])  # (states, n_agents, obs_dim), copy 0
        return th.as_tensor(obs, dtype=th.float32).transpose(0, 1)

    def measure(self) -> dict[str, float]:
        """:return: the greedy return; once the buffer holds states, the saturation (and FACMAC's utilities)"""
        values = {"return": self.greedy_return()}
        if self.model.replay_buffer.size() == 0:
            return values
        policy = self.model.policy
        obs = self.replay_observations()
        with th.no_grad():
            actions = policy.actor(obs)
        mask = policy.action_head.width_mask
        values["saturation"] = float(((actions.abs() >= 0.95) * mask).sum() / (mask.sum() * actions.shape[1]))
        if isinstance(self.model, FACMAC):
            actions = actions.clone().requires_grad_(True)
            utilities = policy.critic.local(obs, obs.new_zeros(obs.shape[1], 0), actions)  # local: no state read
            (gradient,) = th.autograd.grad(utilities.sum(), actions)
            values["utility_std"] = float(utilities.detach().std(dim=1).mean())
            values["utility_grad"] = float((gradient.abs() * mask).sum() / (mask.sum() * actions.shape[1]))
        return values


class Checks(BaseCallback):
    def __init__(self, probe: Probe, out: list[dict[str, float]]):
        super().__init__()
        self.probe, self.out = probe, out

    def _on_step(self) -> bool:
        if self.num_timesteps in CHECKS:
            self.out.append({"step": self.num_timesteps, **self.probe.measure()})
        return True


def run_case(case: str, seed: int) -> dict[str, Any]:
    algo, env, conf, change = CASES[case]
    params = entry(algo, env, conf, change)
    env_kwargs = params.pop("env_kwargs", {})
    th.set_num_threads(1)
    model = ALGOS[algo]("MlpPolicy", make_vec_env(env, n_copies=1, seed=seed, env_kwargs=env_kwargs), seed=seed, **params)
    probe = Probe(model, env, env_kwargs)
    checks = [{"step": 0, **probe.measure()}]
    start = time.perf_counter()
    model.learn(STEPS, callback=Checks(probe, checks))
    return {"case": case, "seed": seed, "seconds": time.perf_counter() - start, "params": repr(params), "checks": checks}


def run(args: argparse.Namespace) -> None:
    cases = args.case or list(CASES)
    if len(cases) > 1 and args.workers > 1:
        # one process per case, a few at a time
        def one(case: str) -> None:
            command = [sys.executable, __file__, "run", "--case", case, "--seed", str(args.seed), "--out", args.out]
            subprocess.run(command, check=True)

        with ThreadPoolExecutor(args.workers) as pool:
            list(pool.map(one, cases))
        return
    for case in cases:
        result = run_case(case, args.seed)
        with open(args.out, "a") as file:
            file.write(json.dumps(result) + "\n")
        print(json.dumps(result), flush=True)


def table(args: argparse.Namespace) -> None:
    results = [json.loads(line) for line in Path(args.results).read_text().splitlines() if line.strip()]
    columns = ["case", "seed", "untrained", "return 20k / 30k / 40k", "saturation 20k / 30k / 40k"]
    columns.append("utility std (mean abs dQ/du) 20k / 30k / 40k")
    print("| " + " | ".join(columns) + " |")
    print("|---|---|---|---|---|---|")
    for result in sorted(results, key=lambda r: (list(CASES).index(r["case"]), r["seed"])):
        checks = {check["step"]: check for check in result["checks"]}
        returns = " / ".join(f"{checks[step]['return']:,.0f}" for step in CHECKS)
        saturation = " / ".join(f"{checks[step]['saturation']:.0%}" for step in CHECKS)
        facmac = "utility_std" in checks[CHECKS[0]]
        spread = ""
        if facmac:
            spread = " / ".join(f"{checks[s]['utility_std']:.2g} ({checks[s]['utility_grad']:.2g})" for s in CHECKS)
        print(f"| {result['case']} | {result['seed']} | {checks[0]['return']:,.0f} | {returns} | {saturation} | {spread} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    run_parser = commands.add_parser("run")
    run_parser.add_argument("--case", nargs="+", choices=list(CASES))
    run_parser.add_argument("--seed", type=int, default=0)
    run_parser.add_argument("--workers", type=int, default=1)
    run_parser.add_argument("--out", default="stability.jsonl")
    table_parser = commands.add_parser("table")
    table_parser.add_argument("results")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    run(args) if args.command == "run" else table(args)


if __name__ == "__main__":
    main()
