"""Where a study's final greedy policies leave the agents: across the gap, and on a target?

A tunnel or simple-tunnel return says how far the agents are from their targets, summed over an episode, not
whether they got through the gap. This script loads every finished run's final model (``<env>.zip``, beside its
evaluations; models are not committed, so it runs where the study ran), plays greedy episodes, and prints per run,
at the last step: how many agents are on their target's side of ``y = 0`` (the gap's line), and the distances the
reward counts with how many of them are within ``--radius``. On individual-reward scenarios (simple tunnel) those are
each agent's distance to its own target; on team-reward ones (tunnel) each target's distance to its nearest agent,
and an agent's target is its nearest. The scenarios' layout is fixed, so one greedy episode is every episode.

Usage::

    python benchmarks/final_positions.py results/fig10-300000 --cells maddpg maddpg_l maddpg_lstm --env tunnel
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_marl.envs.registry import make_scenario
from sb3_marl.envs.scenarios._base import ArenaParallelEnv
from sb3_marl.envs.scenarios._world import entity_positions
from sb3_marl.zoo import ALGOS


def final_positions(
    model: BaseAlgorithm, env: ArenaParallelEnv, episodes: int, seed: int, radius: float
) -> tuple[float, float, float, float]:
    """
    Play ``episodes`` greedy episodes of ``model`` in ``env``.

    :param model: a trained model of ``env``
    :param env: a tunnel or simple-tunnel scenario
    :param episodes: how many episodes
    :param seed: the first episode's reset seed
    :param radius: a distance the reward counts is "on target" below it
    :return: at the last step, averaged over the episodes: the team return, the number of agents on their target's
        side of ``y = 0``, the mean of the distances the reward counts, and how many of them are below ``radius``
    """
    scenario = env.unwrapped.scenario
    own_targets = env.unwrapped.reward_type == "individual"
    returns, across, distances = [], [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        state, start, total = None, np.ones(len(env.possible_agents), dtype=bool), 0.0
        while env.agents:
            actions, state = model.predict(
                np.stack([obs[agent] for agent in env.possible_agents]), state, start, deterministic=True
            )
            start[:] = False
            obs, rewards, _, _, _ = env.step(dict(zip(env.possible_agents, actions, strict=True)))
            total += sum(rewards.values())
        agents, targets = entity_positions(scenario.agents), entity_positions(scenario.targets)
        gaps = np.linalg.norm(agents[:, None] - targets[None], axis=-1)  # (agent, target)
        mine = np.arange(len(agents)) if own_targets else gaps.argmin(axis=1)
        returns.append(total)
        across.append(int(np.sum(np.sign(agents[:, 1]) == np.sign(targets[mine, 1]))))
        distances.append(np.diag(gaps) if own_targets else gaps.min(axis=0))
    distances_ = np.array(distances)
    return (
        float(np.mean(returns)),
        float(np.mean(across)),
        float(distances_.mean()),
        float((distances_ < radius).sum(axis=1).mean()),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", type=Path, help="a study's results folder")
    parser.add_argument("--env", required=True, help="the scenario (tunnel, simple-tunnel-3a, simple-tunnel-6a)")
    parser.add_argument("--cells", nargs="+", required=True, help="algorithm labels (the zoo's algo names)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--episodes", type=int, default=1, help="greedy episodes per run (the layout is fixed)")
    parser.add_argument("--seed", type=int, default=1000, help="seed of the first episode")
    parser.add_argument("--radius", type=float, default=0.2, help="a target is reached within this distance")
    args = parser.parse_args()
    torch.set_num_threads(1)
    env = make_scenario(args.env, max_cycles=100)
    n = len(env.possible_agents)
    print(f"{args.env}: {n} agents; at the last step of a greedy episode:")
    print(f"cell        seed    return  agents across  mean distance  within {args.radius}")
    for cell in args.cells:
        for seed in args.seeds:
            run = args.folder / cell / args.env / f"seed_{seed}"
            model_path = run / cell / f"{args.env}_1" / f"{args.env}.zip"
            if not (run / ".done").exists() or not model_path.exists():
                print(f"{cell:<11} {seed:>4}  (not finished, or its model is not here)")
                continue
            model = ALGOS[cell].load(model_path, device="cpu")
            ret, across, mean_d, near = final_positions(model, env, args.episodes, args.seed, args.radius)
            print(f"{cell:<11} {seed:>4}  {ret:8.1f}  {across:6.1f} of {n}  {mean_d:13.2f}  {near:6.1f} of {n}")
    env.close()


if __name__ == "__main__":
    main()
