"""What each paper figure costs to reproduce at the full budget: measured rates x the paper's step counts.

Every run is built exactly as ``python -m sb3_marl.train --algo A --env E [-params seq_len:L]`` builds it (the
shipped hyperparameter entry, through the rl-zoo experiment manager), then three rates are measured on it:

- ``warm-up steps/s``: the first ``learning_starts`` (100,000) steps act at random and do not update;
- ``train steps/s``: afterwards one update per env step at the entry's batch size; for FACMAC's staged schedule
  (``mixer_start``, Fig. 6) the rate of each stage, the first without the mixer;
- ``eval steps/s``: deterministic evaluation episodes (the figure runs of docs/guide/studies.md evaluate every
  1,000 steps over 10 episodes, i.e. 2,000,000 more env steps over a run).

Each rate is the median of ``--repeats`` timed chunks of about ``--chunk-seconds``. A run's cost is
``1e5 / warm-up + 1.9e6 / train`` (train only; a staged run splits the 1.9e6 at ``mixer_start``) plus
``2e6 / eval`` (with that evaluation), for one seed, on this machine's default torch threads. A JSON line per run
goes to ``--json``.

Usage: ``python benchmarks/paper_cost.py [--figures 4 8 ...] [--repeats 3] [--chunk-seconds 3]``
"""

import argparse
import contextlib
import io
import json
import os
import platform
import statistics
import tempfile
import time

import torch as th

from sb3_marl import evaluate_policy
from sb3_marl.common.env_util import make_vec_env
from sb3_marl.zoo.rl_zoo3_compat import MultiAgentExperimentManager
from sb3_marl.zoo.train import zoo_patched

TOTAL, WARMUP, EVAL_STEPS = 2_000_000, 100_000, 2_000_000

MLP = ["maddpg", "maddpg_l", "maddpg_lstm"]
# figure -> runs (algo, env, seq_len or None for the entry's own)
FIGURES: dict[str, list[tuple[str, str, int | None]]] = {
    "4": [(a, "predator-prey", None) for a in ["maddpg", "maddpg_l", "iddpg", "facmac", "maddpg_lstm"]],
    "5": [(a, "predator-prey", None) for a in ["facmac", "facmac_sim"]],
    "6": [(a, "predator-prey", None) for a in ["facmac", "facmac_staged"]],
    "8": [(a, e, None) for e in ["spread-3a", "spread-6a", "spread-9a"] for a in MLP],
    "10": [(a, "tunnel", None) for a in MLP],
    "11": [(a, e, None) for e in ["simple-tunnel-3a", "simple-tunnel-6a"] for a in MLP],
    "12": [(a, e, 5) for e in ["predator-prey", "spread-3a"] for a in ["maddpg_lstm", "maddpg_attention"]],
    "13": [(a, "predator-prey", n) for n in [5, 20, 50] for a in ["maddpg_lstm", "maddpg_attention", "maddpg_transformer"]],
}


def build(algo: str, env: str, seq_len: int | None, folder: str):
    """The model ``python -m sb3_marl.train`` would build, and its env_kwargs."""
    args = argparse.Namespace(algo=algo, env=env)
    hyperparams = None if seq_len is None else {"seq_len": seq_len}
    with zoo_patched(), contextlib.redirect_stdout(io.StringIO()):
        manager = MultiAgentExperimentManager(
            args, algo, env, folder, eval_freq=-1, n_timesteps=-1, hyperparams=hyperparams, seed=0, verbose=0
        )
        model, _ = manager.setup_experiment()
    return model, manager.env_kwargs


def chunked_rate(run, steps_per_call: int, repeats: int, chunk_seconds: float) -> float:
    """Median steps/s of ``repeats`` chunks, each about ``chunk_seconds`` long (sized from a probe)."""
    start = time.perf_counter()
    run(steps_per_call)
    probe = steps_per_call / (time.perf_counter() - start)
    calls = max(1, round(probe * chunk_seconds / steps_per_call))
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            run(steps_per_call)
        rates.append(calls * steps_per_call / (time.perf_counter() - start))
    return statistics.median(rates)


def measure(algo: str, env: str, seq_len: int | None, repeats: int, chunk_seconds: float) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        model, env_kwargs = build(algo, env, seq_len, folder)
        batch = model.batch_size

        def learn(steps: int) -> None:
            model.learn(steps, reset_num_timesteps=False)

        warm = chunked_rate(learn, 100, repeats, chunk_seconds)  # still inside learning_starts: random actions
        model.learning_starts = 0  # the buffer holds more than a batch by now
        train = chunked_rate(learn, 10, repeats, chunk_seconds)
        # FACMAC's staged schedule: `train` was the first stage (no mixer); the second stage trains the mixer too
        mixer_start = min(max(getattr(model, "mixer_start", 0), WARMUP), TOTAL)
        if mixer_start > WARMUP:
            model.mixer_start = 0
            second = chunked_rate(learn, 10, repeats, chunk_seconds)
        eval_env = make_vec_env(env, seed=1, env_kwargs=env_kwargs)
        episode_steps = env_kwargs.get("max_cycles", 100)

        def evaluate(steps: int) -> None:
            evaluate_policy(model, eval_env, n_eval_episodes=steps // episode_steps)

        evaluation = chunked_rate(evaluate, episode_steps, repeats, chunk_seconds)
        model.env.close()
        eval_env.close()
    if mixer_start > WARMUP:
        train_s = WARMUP / warm + (mixer_start - WARMUP) / train + (TOTAL - mixer_start) / second
    else:
        train_s = WARMUP / warm + (TOTAL - WARMUP) / train
    return {
        "algo": algo,
        "env": env,
        "seq_len": model.seq_len,
        "batch_size": batch,
        "warmup_steps_per_s": round(warm, 1),
        "train_steps_per_s": round(train, 2),
        **({"second_stage_train_steps_per_s": round(second, 2), "mixer_start": mixer_start} if mixer_start > WARMUP else {}),
        "eval_steps_per_s": round(evaluation, 1),
        "train_hours": round(train_s / 3600, 2),
        "with_eval_hours": round((train_s + EVAL_STEPS / evaluation) / 3600, 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--figures", nargs="+", default=list(FIGURES), choices=list(FIGURES))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--chunk-seconds", type=float, default=3.0)
    parser.add_argument("--json", default=os.path.join(os.path.dirname(__file__), "results", "paper_cost.jsonl"))
    args = parser.parse_args()
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch {th.__version__}, "
          f"{th.get_num_threads()} threads")
    print("| fig | algo | env | seq_len | batch | warm-up steps/s | train steps/s | eval steps/s | h train | h with eval |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    done: dict[tuple, dict] = {}
    os.makedirs(os.path.dirname(args.json), exist_ok=True)
    for figure in args.figures:
        for algo, env, seq_len in FIGURES[figure]:
            key = (algo, env, seq_len)
            if key not in done:
                done[key] = measure(algo, env, seq_len, args.repeats, args.chunk_seconds)
                with open(args.json, "a") as file:
                    file.write(json.dumps({"figure": figure, **done[key]}) + "\n")
            r = done[key]
            print(
                f"| {figure} | {algo} | {env} | {r['seq_len'] or '-'} | {r['batch_size']} | {r['warmup_steps_per_s']} | "
                f"{r['train_steps_per_s']} | {r['eval_steps_per_s']} | {r['train_hours']} | {r['with_eval_hours']} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
