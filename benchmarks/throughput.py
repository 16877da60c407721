"""Training throughput of MADDPG, MADDPG_L and IDDPG on mpe2 simple_spread_v4, and a floor for the update.

Setting (as issue 2 fixes it): N = 3, 6, 9 agents, ``max_cycles=100``, one env copy, one update per env step at
batch 256, ``net_arch=[64, 64]``, one torch thread. Reported per algorithm and N, medians over ``--repeats``:

- ``steps/s``: env steps per second of ``learn()`` (buffer already past ``learning_starts``);
- ``update ms``: one ``train(gradient_steps=1)`` call (sample + critic and actor steps + soft updates);
- ``floor ms``: the same tensor math of one MADDPG update (so ``ratio`` is meaningful for MADDPG only), written
  minimally in eager PyTorch outside the library (plain tensors, no modules), including sampling, both Adam steps
  and the soft updates;
- a profile of one env step: env, action selection, buffer add, buffer sample.

With ``--share none all`` each algorithm is measured with each ``share_parameters`` mode, with ``--precision fp32
bf16 bf16-all`` with each ``precision`` (``bf16-all``: every network in bfloat16), and with ``--stabilisers off clip
reg both`` with the stabilisers off, with ``max_grad_norm=0.5``, with ``action_reg_coef=1e-3`` and with both (all
combinations alternate within a repeat, so drift hits them alike); the update time of each is also given as a ratio
to the first combination's (``vs first``).

Usage: ``python benchmarks/throughput.py [--agents 3 6 9] [--repeats 3] [--steps 1000] [--share none all]
[--precision fp32 bf16 bf16-all] [--stabilisers off clip reg both]``
"""

import argparse
import json
import os
import platform
import statistics
import time
from collections import defaultdict

import numpy as np
import torch as th
from mpe2 import simple_spread_v4

from sb3_marl import FACMAC, IDDPG, MADDPG, MADDPG_L, MATD3
from sb3_marl.envs import make_vec_env

BATCH = 256
HIDDEN = 64
#: the settings of ``--precision``: ``bf16`` is the library's choice per network (fp32 where bfloat16 does not pay,
#: or where the hardware has no bfloat16 units); ``bf16-all`` autocasts every network, as ``bf16`` did before
PRECISIONS = {"fp32": "fp32", "bf16": "bf16", "bf16-all": {"actor": "bf16", "critic": "bf16"}}
#: the settings of ``--stabilisers``: the algorithm's arguments
STABILISERS = {
    "off": {},
    "clip": {"max_grad_norm": 0.5},
    "reg": {"action_reg_coef": 1e-3},
    "both": {"max_grad_norm": 0.5, "action_reg_coef": 1e-3},
}


def make_env(n_agents: int, local_ratio: float):
    return make_vec_env(
        lambda: simple_spread_v4.parallel_env(N=n_agents, max_cycles=100, continuous_actions=True, local_ratio=local_ratio),
        seed=0,
    )


def build(algo, n_agents: int, warmup: int, policy: str = "MlpPolicy", env=None, share: str = "none", **kwargs):
    """
    The model of the benchmark setting, trained ``warmup`` steps (on mpe2 spread unless ``env`` is given), with
    ``share_parameters=share`` (``kwargs``: more of the algorithm's arguments, e.g. ``precision``).
    """
    model = algo(
        policy,
        # FACMAC needs the team reward: spread's global reward only.
        env if env is not None else make_env(n_agents, local_ratio=0.0 if algo is FACMAC else 0.5),
        batch_size=BATCH,
        learning_starts=BATCH,
        train_freq=1,
        gradient_steps=1,
        policy_kwargs={"net_arch": [HIDDEN, HIDDEN], "share_parameters": share},
        seed=0,
        **kwargs,
    )
    model.learn(warmup)  # fills the buffer past learning_starts and warms up the kernels
    return model


def record(out: str, row: dict, line: str) -> None:
    """Print a result's table line and append the result to the JSON-lines file ``out``."""
    print(line, flush=True)
    with open(out, "a") as f:
        f.write(json.dumps(row) + "\n")


def time_learn(model, steps: int) -> float:
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def time_update(model, n: int) -> float:
    start = time.perf_counter()
    for _ in range(n):
        model.train(gradient_steps=1, batch_size=BATCH)
    return (time.perf_counter() - start) / n * 1e3


def profile_step(model, n: int) -> dict[str, float]:
    """Milliseconds per env step spent in the env, action selection, buffer add and buffer sample."""
    env, buf = model.env, model.replay_buffer
    obs = env.reset()
    state = env.get_state()
    actions, buffer_actions = model._sample_action(0, None, env.num_envs)
    timings = {}
    start = time.perf_counter()
    for _ in range(n):
        new_obs, rewards, dones, infos = env.step(actions)
    timings["env"] = (time.perf_counter() - start) / n * 1e3
    model._last_obs = obs
    start = time.perf_counter()
    for _ in range(n):
        model._sample_action(0, None, env.num_envs)
    timings["act"] = (time.perf_counter() - start) / n * 1e3
    start = time.perf_counter()
    for _ in range(n):
        buf.add(obs, new_obs, buffer_actions, rewards, dones, infos, state=state, next_state=state)
    timings["buffer_add"] = (time.perf_counter() - start) / n * 1e3
    start = time.perf_counter()
    for _ in range(n):
        buf.sample(BATCH)
    timings["buffer_sample"] = (time.perf_counter() - start) / n * 1e3
    return timings


class FloorMADDPG:
    """
    One MADDPG update for all agents in minimal eager PyTorch: weights as plain (agent, in, out) tensors,
    first critic layer split into a state part and the joint action, sampled from tensors with one index.
    """

    def __init__(self, n_agents: int, obs_dim: int, act_dim: int, state_dim: int, size: int = 10_000):
        n, h = n_agents, HIDDEN
        self.n, self.act_dim, self.state_dim = n, act_dim, state_dim
        g = th.Generator().manual_seed(0)

        def w(*shape):
            return (th.rand(*shape, generator=g) * 2 - 1) / np.sqrt(shape[-2] if len(shape) > 1 else 1)

        joint = state_dim + n * act_dim
        zeros = th.zeros
        self.actor = [w(n, obs_dim, h), zeros(n, 1, h), w(n, h, h), zeros(n, 1, h), w(n, h, act_dim), zeros(n, 1, act_dim)]
        self.critic = [w(joint, n, h), zeros(n, 1, h), w(n, h, h), zeros(n, 1, h), w(n, h, 1), zeros(n, 1, 1)]
        for p in self.actor + self.critic:
            p.requires_grad_(True)
        self.actor_t = [p.detach().clone() for p in self.actor]
        self.critic_t = [p.detach().clone() for p in self.critic]
        # The same optimizer configuration as the library's default (fused Adam).
        self.opt_a = th.optim.Adam(self.actor, lr=1e-3, fused=True)
        self.opt_c = th.optim.Adam(self.critic, lr=1e-2, fused=True)
        self.data = {
            "obs": th.randn(size, n, obs_dim),
            "next_obs": th.randn(size, n, obs_dim),
            "act": th.rand(size, n, act_dim) * 2 - 1,
            "rew": th.randn(size, n),
            "done": th.zeros(size, n),
            "state": th.randn(size, state_dim),
            "next_state": th.randn(size, state_dim),
        }
        self.size = size

    @staticmethod
    def mlp(p, x):
        x = th.relu(th.baddbmm(p[1], x, p[0]))
        x = th.relu(th.baddbmm(p[3], x, p[2]))
        return th.tanh(th.baddbmm(p[5], x, p[4]))

    def q(self, p, state, act, pi=None):
        b = state.shape[0]
        x = th.cat([state, act.reshape(b, -1)], 1)
        h = (x @ p[0].view(x.shape[1], -1)).view(b, self.n, -1).transpose(0, 1) + p[1]
        if pi is not None:
            w_own = p[0][self.state_dim :].view(self.n, self.act_dim, self.n, -1)
            idx = th.arange(self.n)
            h = th.baddbmm(h, pi - act.transpose(0, 1), w_own[idx, :, idx, :])
        h = th.relu(th.baddbmm(p[3], th.relu(h), p[2]))
        return th.baddbmm(p[5], h, p[4]).squeeze(-1)  # (n, batch)

    def update(self, gamma: float = 0.95, tau: float = 0.01) -> None:
        idx = th.randint(0, self.size, (BATCH,))
        d = {k: v[idx] for k, v in self.data.items()}
        obs, next_obs = d["obs"].transpose(0, 1), d["next_obs"].transpose(0, 1)
        with th.no_grad():
            next_act = self.mlp(self.actor_t, next_obs).transpose(0, 1)
            target = d["rew"].T + gamma * (1 - d["done"].T) * self.q(self.critic_t, d["next_state"], next_act)
        loss_c = (self.q(self.critic, d["state"], d["act"]) - target).pow(2).mean(1).sum()
        self.opt_c.zero_grad()
        loss_c.backward()
        self.opt_c.step()
        pi = self.mlp(self.actor, obs)
        loss_a = -self.q(self.critic, d["state"], d["act"], pi).mean(1).sum()
        self.opt_a.zero_grad()
        loss_a.backward(inputs=self.actor)
        self.opt_a.step()
        with th.no_grad():
            for src, dst in ((self.actor, self.actor_t), (self.critic, self.critic_t)):
                th._foreach_lerp_(dst, src, tau)


def guard_cost(n_agents: int, repeats: int, steps: int = 2000) -> None:
    """Env steps/s of the VecEnv with its non-finite checks on and off, interleaved; prints the median ratio."""
    rng = np.random.default_rng(0)
    rates: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(repeats):
        for check in (True, False):
            env = make_vec_env(
                lambda: simple_spread_v4.parallel_env(N=n_agents, max_cycles=100, continuous_actions=True),
                seed=0,
                check_finite=check,
            )
            env.reset()
            actions = rng.uniform(0, 1, (steps, env.num_envs, 5)).astype(np.float32)
            start = time.perf_counter()
            for t in range(steps):
                env.step(actions[t])
            rates[check].append(steps / (time.perf_counter() - start))
    ratio = statistics.median(off / on for on, off in zip(rates[True], rates[False], strict=True))
    print(
        f"N={n_agents}: env steps/s checked {statistics.median(rates[True]):.0f}, unchecked "
        f"{statistics.median(rates[False]):.0f}; the checks cost {100 * (ratio - 1):.1f}% of an env step",
        flush=True,
    )


def time_floor(n_agents: int, obs_dim: int, n: int) -> float:
    floor = FloorMADDPG(n_agents, obs_dim, 5, n_agents * obs_dim)
    for _ in range(20):
        floor.update()
    start = time.perf_counter()
    for _ in range(n):
        floor.update()
    return (time.perf_counter() - start) / n * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, nargs="+", default=[3, 6, 9])
    parser.add_argument(
        "--algos",
        nargs="+",
        default=["MADDPG", "MADDPG_L", "IDDPG"],
        choices=["MADDPG", "MADDPG_L", "IDDPG", "MATD3", "FACMAC", "FACMAC_SIM", "FACMAC_STAGE1"],
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=1000, help="env steps timed per learn() measurement")
    parser.add_argument("--updates", type=int, default=300, help="updates timed per update measurement")
    parser.add_argument("--out", default="benchmarks/results/throughput.jsonl")
    parser.add_argument("--guard-cost", action="store_true", help="only time the VecEnv's non-finite checks, on vs off")
    parser.add_argument(
        "--share", nargs="+", default=["none"], choices=["none", "actors", "critics", "all"], help="share_parameters modes"
    )
    parser.add_argument("--precision", nargs="+", default=["fp32"], choices=list(PRECISIONS), help="precision settings")
    parser.add_argument("--stabilisers", nargs="+", default=["off"], choices=list(STABILISERS), help="stabiliser settings")
    parser.add_argument("--no-learn", action="store_true", help="time the update only (no steps/s, floor or profile)")
    args = parser.parse_args()
    th.set_num_threads(1)
    if args.guard_cost:
        for n_agents in args.agents:
            guard_cost(n_agents, args.repeats)
        return
    # name -> (class, arguments); FACMAC's variants: simulated utilities (Fig. 5), the staged schedule's first stage
    # (local critics, no mixer) and second stage (= FACMAC's update) (Fig. 6)
    algos = {
        "MADDPG": (MADDPG, {}),
        "MADDPG_L": (MADDPG_L, {}),
        "IDDPG": (IDDPG, {}),
        "MATD3": (MATD3, {}),
        "FACMAC": (FACMAC, {}),
        "FACMAC_SIM": (FACMAC, {"utilities": "simulated"}),
        "FACMAC_STAGE1": (FACMAC, {"mixer_start": 10**9}),
    }
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    print(f"torch {th.__version__}, {th.get_num_threads()} thread, {platform.processor() or platform.machine()}")
    print(
        f"{'algo':13s} {'N':>2s} {'share':7s} {'params':>7s} {'steps/s':>8s} {'update ms':>9s} {'floor ms':>8s} "
        f"{'ratio':>5s} {'prec':4s} {'vs first':>8s}  profile ms/step"
    )
    combinations = [
        (mode, precision, stabiliser) for mode in args.share for precision in args.precision for stabiliser in args.stabilisers
    ]
    for n_agents in args.agents:
        obs_dim = 6 * n_agents
        for name in args.algos:
            runs: dict[tuple[str, str, str], dict[str, list]] = {key: defaultdict(list) for key in combinations}
            for _ in range(args.repeats):
                for mode, precision, stabilisers in combinations:
                    algo, kwargs = algos[name]
                    options = {**STABILISERS[stabilisers], **kwargs}
                    model = build(algo, n_agents, warmup=BATCH + 100, share=mode, precision=PRECISIONS[precision], **options)
                    run = runs[(mode, precision, stabilisers)]
                    run["params"].append(sum(model.policy.n_parameters().values()))
                    if args.no_learn:
                        run["update_ms"].append(time_update(model, args.updates))
                        continue
                    run["steps_per_s"].append(time_learn(model, args.steps))
                    # Floor and library update alternate within one repeat, so drift hits both alike.
                    run["floor_ms"].append(time_floor(n_agents, obs_dim, args.updates))
                    run["update_ms"].append(time_update(model, args.updates))
                    run["profiles"].append(profile_step(model, 200))
            first = runs[combinations[0]]["update_ms"]
            for (mode, precision, stabilisers), run in runs.items():
                vs_first = statistics.median(u / f for u, f in zip(run["update_ms"], first, strict=True))
                if args.no_learn:
                    row = {"algo": name, "n_agents": n_agents, "share_parameters": mode, "precision": precision,
                           "stabilisers": stabilisers, "update_ms": statistics.median(run["update_ms"]),
                           "vs_first_mode": vs_first, "runs": {"update_ms": run["update_ms"]}, "torch": th.__version__,
                           "time": time.strftime("%Y-%m-%d %H:%M:%S")}
                    record(args.out, row, f"{name:13s} {n_agents:2d} {mode:7s} {precision:4s} {stabilisers:5s} "
                           f"update {row['update_ms']:7.3f} ms  vs first {vs_first:5.3f}")
                    continue
                updates, floors, profiles = run["update_ms"], run["floor_ms"], run["profiles"]
                row = {
                    "algo": name,
                    "n_agents": n_agents,
                    "share_parameters": mode,
                    "precision": precision,
                    "parameters": run["params"][0],
                    "steps_per_s": statistics.median(run["steps_per_s"]),
                    "update_ms": statistics.median(updates),
                    "floor_ms": statistics.median(floors),
                    "ratio": statistics.median(u / f for u, f in zip(updates, floors, strict=True)),
                    "stabilisers": stabilisers,
                    "vs_first_mode": vs_first,
                    "profile_ms": {k: statistics.median(p[k] for p in profiles) for k in profiles[0]},
                    "runs": {key: run[key] for key in ("steps_per_s", "update_ms", "floor_ms")},
                    "torch": th.__version__,
                    "time": time.strftime("%Y-%m-%d %H:%M:%S"),
                }
                prof = " ".join(f"{k}={v:.3f}" for k, v in row["profile_ms"].items())
                record(
                    args.out,
                    row,
                    f"{name:13s} {n_agents:2d} {mode:7s} {row['parameters']:7d} {row['steps_per_s']:8.1f} "
                    f"{row['update_ms']:9.2f} {row['floor_ms']:8.2f} {row['ratio']:5.2f} {precision:4s} "
                    f"{row['vs_first_mode']:8.2f} {stabilisers:5s} {prof}",
                )


if __name__ == "__main__":
    main()
