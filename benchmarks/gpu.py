"""MADDPG on a GPU: update time, env steps per second in the paper's regime, and the projected wall time of a run.

The paper's regime: one env copy, one update of batch 256 per env step, ``net_arch=[64, 64]`` (the setting of
``benchmarks/throughput.py``), on spread-3a. For the MLP actor and each sequence actor at each ``--seq-lens``, and
for the replay buffer's storage on the host (numpy) and on the device (``device_storage=True``), with each
``--precision``:

- ``update ms``: one ``train(gradient_steps=1)`` call (it ends with the loss logging's device-to-host read, so the
  GPU's work is included);
- ``steps/s``: env steps per second of ``learn()`` (env, acting, storing, updating);
- ``2M h``: the projected hours of a 2,000,000-step run (the paper's budget) at that rate.

The variants alternate within each repeat (drift hits them alike). On a machine without a GPU it runs on the CPU
(``--device cpu``), which checks the script and gives the CPU's numbers for comparison.

Usage: ``python benchmarks/gpu.py [--device cuda] [--repeats 3] [--steps 500] [--seq-lens 5 20 50]
[--precision fp32 bf16 bf16-all]``
"""

import argparse
import os
import statistics
import time

import torch as th
from throughput import BATCH, PRECISIONS, build, record, time_learn, time_update

from sb3_marl import MADDPG
from sb3_marl.envs import make_vec_env

PAPER_STEPS = 2_000_000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda" if th.cuda.is_available() else "cpu")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=500, help="env steps timed per learn() measurement")
    parser.add_argument("--updates", type=int, default=100, help="updates timed per update measurement")
    parser.add_argument("--seq-lens", type=int, nargs="+", default=[5, 20, 50])
    parser.add_argument(
        "--policies", nargs="+", default=["MlpPolicy", "LstmPolicy", "AttentionPolicy", "TransformerPolicy"]
    )
    parser.add_argument("--precision", nargs="+", default=["fp32"], choices=list(PRECISIONS))
    parser.add_argument("--out", default="benchmarks/results/gpu.jsonl")
    args = parser.parse_args()
    th.set_num_threads(1)
    device = th.device(args.device)
    name = th.cuda.get_device_name(device) if device.type == "cuda" else "CPU, one thread"
    print(f"torch {th.__version__}, {name}")
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    configs = [(policy, None if policy == "MlpPolicy" else seq_len) for policy in args.policies for seq_len in args.seq_lens]
    configs = list(dict.fromkeys(configs))  # the MLP once
    variants = [(storage, precision) for storage in ("host", "device") for precision in args.precision]
    print(f"{'policy':18s} {'seq_len':>7s} {'storage':7s} {'prec':4s} {'update ms':>9s} {'steps/s':>8s} {'2M h':>7s}")
    for policy, seq_len in configs:
        kwargs = {"seq_len": seq_len} if seq_len else {}
        models = {
            (storage, precision): build(
                MADDPG,
                3,
                BATCH + 50,
                policy=policy,
                env=make_vec_env("spread-3a", seed=0),
                device=device,
                precision=PRECISIONS[precision],
                replay_buffer_kwargs={"device_storage": storage == "device"},
                **kwargs,
            )
            for storage, precision in variants
        }
        runs = {variant: {"update_ms": [], "steps_per_s": []} for variant in variants}
        for _ in range(args.repeats):
            for variant, model in models.items():
                runs[variant]["update_ms"].append(time_update(model, args.updates))
                runs[variant]["steps_per_s"].append(time_learn(model, args.steps))
        for (storage, precision), run in runs.items():
            rate = statistics.median(run["steps_per_s"])
            row = {
                "device": name,
                "policy": policy,
                "seq_len": seq_len,
                "storage": storage,
                "precision": precision,
                "update_ms": statistics.median(run["update_ms"]),
                "steps_per_s": rate,
                "projected_2m_hours": PAPER_STEPS / rate / 3600,
                "runs": run,
                "torch": th.__version__,
                "time": time.strftime("%Y-%m-%d %H:%M:%S"),
            }
            record(
                args.out,
                row,
                f"{policy:18s} {seq_len or '-':>7} {storage:7s} {precision:4s} {row['update_ms']:9.2f} {rate:8.1f} "
                f"{row['projected_2m_hours']:7.1f}",
            )


if __name__ == "__main__":
    main()
