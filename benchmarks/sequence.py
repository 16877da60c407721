"""Sequence actors: memory of the sequence buffer and training throughput of MADDPG with each actor.

- Bytes per stored joint transition of ``SequenceReplayBuffer`` at ``seq_len`` 5, 20, 50 next to the flat
  ``MultiAgentReplayBuffer`` (spread-3a, 3 agents).
- Env steps per second of MADDPG on spread-3a with MlpPolicy and with LstmPolicy, AttentionPolicy and
  TransformerPolicy at ``seq_len`` 5, 20, 50, in the setting of ``benchmarks/throughput.py`` (one env copy, one
  update per env step at batch 256, ``net_arch=[64, 64]``, one torch thread), and the update time alone.
  Medians over ``--repeats``; the MLP baseline is measured in the same process.

Usage: ``python benchmarks/sequence.py [--repeats 3] [--steps 300] [--seq-lens 5 20 50]``
"""

import argparse
import json
import os
import statistics
import time

import torch as th
from throughput import BATCH, build, time_learn, time_update

from sb3_marl import MADDPG
from sb3_marl.common.buffers import MultiAgentReplayBuffer, SequenceReplayBuffer
from sb3_marl.envs import make_vec_env


def buffer_bytes(seq_lens: list[int], size: int = 10_000) -> dict[str, float]:
    env = make_vec_env("spread-3a")
    spaces = (env.observation_space, env.action_space)
    rows = {"flat": MultiAgentReplayBuffer(size, *spaces, layout=env.layout).nbytes / size}
    for seq_len in seq_lens:
        rows[f"seq_len={seq_len}"] = SequenceReplayBuffer(size, *spaces, layout=env.layout, seq_len=seq_len).nbytes / size
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--updates", type=int, default=50)
    parser.add_argument("--seq-lens", type=int, nargs="+", default=[5, 20, 50])
    parser.add_argument("--out", default="benchmarks/results/sequence.jsonl")
    args = parser.parse_args()
    th.set_num_threads(1)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)

    print("bytes per stored joint transition (spread-3a):")
    for name, value in buffer_bytes(args.seq_lens).items():
        print(f"  {name:12s} {value:8.1f}")

    configs = [("MlpPolicy", None)] + [
        (policy, seq_len) for seq_len in args.seq_lens for policy in ("LstmPolicy", "AttentionPolicy", "TransformerPolicy")
    ]
    print(f"{'policy':18s} {'seq_len':>7s} {'steps/s':>8s} {'update ms':>9s}")
    for policy, seq_len in configs:
        rates, updates = [], []
        for _ in range(args.repeats):
            kwargs = {"seq_len": seq_len} if seq_len else {}
            model = build(MADDPG, 3, BATCH + 50, policy=policy, env=make_vec_env("spread-3a", seed=0), **kwargs)
            rates.append(time_learn(model, args.steps))
            updates.append(time_update(model, args.updates))
        row = {
            "policy": policy,
            "seq_len": seq_len,
            "steps_per_s": statistics.median(rates),
            "update_ms": statistics.median(updates),
            "runs": {"steps_per_s": rates, "update_ms": updates},
            "time": time.strftime("%Y-%m-%d %H:%M:%S"),
        }
        print(f"{policy:18s} {seq_len or '-':>7} {row['steps_per_s']:8.1f} {row['update_ms']:9.2f}", flush=True)
        with open(args.out, "a") as f:
            f.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
