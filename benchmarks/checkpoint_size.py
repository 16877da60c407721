"""Training checkpoint size and write time, against SB3's ``save_replay_buffer`` of the same buffer.

For spread-3a and spread-9a (the paper's scenarios, buffer 500,000 joint steps), the buffer is filled with 10,000
real steps (random actions), tiled to 10k, 100k and 500k stored steps. For each it prints:

- the checkpoint's bytes and write seconds, uncompressed and with the buffer deflated (``compress=True``);
- SB3's way, ``save_replay_buffer``: the whole buffer object pickled, every array at its full capacity and the
  global state stored beside the observations (as before the state stopped being stored twice): computed from the
  arrays' sizes, and written once for spread-3a to check the computation;
- bytes per stored transition with and without the duplicated state.

Usage: ``python benchmarks/checkpoint_size.py [--envs spread-3a spread-9a] [--sizes 10000 100000 500000]``
"""

import argparse
import os
import tempfile
import time

import numpy as np
import torch as th

from sb3_marl import MADDPG
from sb3_marl.envs import make_vec_env

REAL_STEPS = 10_000


def filled_model(env_name: str) -> MADDPG:
    model = MADDPG("MlpPolicy", make_vec_env(env_name, seed=0), learning_starts=REAL_STEPS + 1, seed=0)
    model.learn(REAL_STEPS)  # random actions only: fills the buffer, no update
    return model


def set_stored(model: MADDPG, steps: int) -> None:
    """Tile the real rows to ``steps`` stored steps."""
    buffer = model.replay_buffer
    for name in buffer.array_names:
        array = getattr(buffer, name)
        array[:steps] = np.resize(array[:REAL_STEPS], (steps, *array.shape[1:]))
    buffer.pos, buffer.full = steps % buffer.buffer_size, steps == buffer.buffer_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=["spread-3a", "spread-9a"])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 500_000])
    args = parser.parse_args()
    th.set_num_threads(1)
    print("| env | stored steps | checkpoint MB | write s | compressed MB | write s | SB3 save_replay_buffer MB |")
    print("|---|---|---|---|---|---|---|")
    for env_name in args.envs:
        model = filled_model(env_name)
        buffer, lay = model.replay_buffer, model.agent_layout
        row = 4 * lay.n_agents * (2 * lay.max_obs_dim + lay.max_act_dim + 3)  # observations twice, actions, 3 scalars
        with_state = row + 4 * 2 * lay.state_dim
        whole = with_state * buffer.buffer_size  # every array at capacity, the state stored twice
        with tempfile.TemporaryDirectory() as folder:
            if env_name == args.envs[0]:
                path = os.path.join(folder, "buffer.pkl")
                model.save_replay_buffer(path)
                print(f"# written: SB3's save_replay_buffer of this buffer {os.path.getsize(path) / 1e6:.0f} MB "
                      f"(without the duplicated state); with it {whole / 1e6:.0f} MB", flush=True)
                os.remove(path)
            for steps in args.sizes:
                set_stored(model, steps)
                sizes = []
                for compress in (False, True):
                    start = time.perf_counter()
                    path = model.save_checkpoint(os.path.join(folder, f"c{int(compress)}"), compress=compress)
                    sizes += [os.path.getsize(path) / 1e6, time.perf_counter() - start]
                    os.remove(path)
                print(f"| {env_name} | {steps:,} | {sizes[0]:.1f} | {sizes[1]:.2f} | {sizes[2]:.1f} | {sizes[3]:.2f} | "
                      f"{whole / 1e6:.0f} |", flush=True)
        print(f"# {env_name}: {with_state} bytes per stored transition with the state stored, {row} without "
              f"({100 * (1 - row / with_state):.0f}% less)", flush=True)
        model.env.close()


if __name__ == "__main__":
    main()
