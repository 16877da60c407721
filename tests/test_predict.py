import numpy as np
import pytest
from conftest import ALGOS, TINY, spread, tag
from stable_baselines3.common.utils import LinearSchedule

from sb3_marl import MADDPG
from sb3_marl.envs import make_vec_env


@pytest.mark.parametrize("algo", ALGOS)
def test_predict_on_parallel_env_dicts(algo):
    par_env = tag()
    model = algo("MlpPolicy", tag(), seed=0, **TINY)
    obs, _ = par_env.reset(seed=0)
    actions, state = model.predict(obs, deterministic=True)
    assert state is None and set(actions) == set(par_env.agents)
    assert all(par_env.action_space(agent).contains(actions[agent]) for agent in par_env.agents)
    # The same actions as on the VecEnv's padded arrays.
    venv = make_vec_env(tag, seed=0)
    flat, _ = model.predict(venv.reset(), deterministic=True)
    np.testing.assert_allclose(np.stack([actions[a] for a in par_env.possible_agents]), flat, rtol=1e-6)
    # And a ParallelEnv steps with them.
    par_env.step(actions)


def test_predict_accepts_copy_major_arrays():
    env = make_vec_env(spread, n_copies=2, seed=0)
    model = MADDPG("MlpPolicy", env, seed=0, **TINY)
    obs = env.reset()
    flat, _ = model.predict(obs)
    grouped, _ = model.predict(obs.reshape(2, 3, -1))
    np.testing.assert_array_equal(flat, grouped)
    assert flat.dtype == np.float32 and ((flat >= 0) & (flat <= 1)).all()  # MPE actions live in [0, 1]


def test_predict_rejects_missing_agents():
    model = MADDPG("MlpPolicy", spread(), **TINY)
    with pytest.raises(ValueError, match="lacks agents"):
        model.predict({"agent_0": np.zeros(18, np.float32)})


def test_learning_rate_schedules():
    model = MADDPG(
        "MlpPolicy",
        make_vec_env(spread, seed=0),
        learning_rate=LinearSchedule(1e-3, 1e-4, 1.0),
        critic_learning_rate=lambda progress: 1e-2 * (0.5 + 0.5 * progress),
        **TINY,
    )
    model.learn(100)
    actor_lr = model.actor.optimizer.param_groups[0]["lr"]
    critic_lr = model.critic.optimizer.param_groups[0]["lr"]
    # The last update ran at the end of training (progress remaining 0): each optimizer at its schedule's end.
    assert np.isclose(actor_lr, 1e-4) and np.isclose(critic_lr, 5e-3)
    assert model.logger.name_to_value["train/critic_learning_rate"] == pytest.approx(critic_lr)
