"""A short demo of the main job: MADDPG on a cooperative spread task, team return before and after training.

Runs in a few minutes on 2 CPU cores: ``python examples/demo.py [--steps 30000]``.
"""

import argparse

import torch as th
from mpe2 import simple_spread_v4

from sb3_marl import MADDPG, evaluate_policy
from sb3_marl.envs import make_vec_env


def spread():
    # The standard MPE cooperative navigation: 3 agents cover 3 landmarks, 25-step episodes.
    return simple_spread_v4.parallel_env(N=3, max_cycles=25, continuous_actions=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    th.set_num_threads(1)

    env = make_vec_env(spread, n_copies=1, seed=args.seed)
    eval_env = make_vec_env(spread, n_copies=1)
    model = MADDPG(
        "MlpPolicy",
        env,
        learning_rate=1e-3,
        critic_learning_rate=1e-2,
        learning_starts=5_000,
        batch_size=256,
        seed=args.seed,
        verbose=0,
    )

    eval_env.seed(1_000)
    before, _ = evaluate_policy(model, eval_env, n_eval_episodes=20)
    print(f"team return before training: {before:.1f}")
    model.learn(args.steps, progress_bar=True)
    eval_env.seed(1_000)  # the same 20 evaluation episodes
    after, _, agents = evaluate_policy(model, eval_env, n_eval_episodes=20, return_agent_rewards=True)
    print(f"team return after {args.steps} steps: {after:.1f}  (per agent: "
          + ", ".join(f"{a} {r:.1f}" for a, r in agents.items()) + ")")


if __name__ == "__main__":
    main()
