"""MADDPG really learns: on 2-agent spread its greedy policy beats random actions by a clear margin.

Measured (5,000 env steps, 20 evaluation episodes, seeds 0-3): MADDPG -21 to -27 against random -43.6, a
margin of 17-22. With the critic update switched off the same run scores -51 (worse than random), so the
margin of 10 asserted here fails without learning.
"""

import numpy as np
from conftest import spread

from sb3_marl import MADDPG, evaluate_policy
from sb3_marl.envs import make_vec_env

MARGIN = 10.0


class RandomPolicy:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.random.uniform(0.0, 1.0, (len(obs), 5)).astype(np.float32), state


def test_maddpg_beats_random_on_spread():
    def env_fn():
        return spread(n_agents=2, max_cycles=25)

    eval_env = make_vec_env(env_fn)
    np.random.seed(0)
    eval_env.seed(123)
    random_return, _ = evaluate_policy(RandomPolicy(), eval_env, n_eval_episodes=20)

    model = MADDPG(
        "MlpPolicy",
        make_vec_env(env_fn, seed=0),
        learning_starts=1000,
        batch_size=128,
        seed=0,
        policy_kwargs={"net_arch": [64, 64]},
    )
    model.learn(5000)
    eval_env.seed(123)  # the same episodes
    maddpg_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=20)
    assert maddpg_return > random_return + MARGIN, f"MADDPG {maddpg_return:.1f} vs random {random_return:.1f}"
