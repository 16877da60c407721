import gymnasium as gym
import numpy as np
import pytest
from conftest import TINY, spread, tag
from gymnasium import spaces
from mpe2 import simple_spread_v4
from toy_envs import ToyEnv

from sb3_marl import MADDPG, MADDPG_L
from sb3_marl.envs import make_vec_env


def test_aec_env():
    with pytest.raises(TypeError, match="AEC env.*parallel_env"):
        MADDPG("MlpPolicy", simple_spread_v4.env(continuous_actions=True))


def test_discrete_actions():
    with pytest.raises(TypeError, match="agent_0.*Discrete.*continuous_actions=True"):
        MADDPG("MlpPolicy", simple_spread_v4.parallel_env())


@pytest.mark.parametrize(
    "space", [spaces.Dict({"x": spaces.Box(-1, 1, (2,))}), spaces.Tuple([spaces.Box(-1, 1, (2,))])], ids=["dict", "tuple"]
)
def test_dict_and_tuple_observations(space):
    with pytest.raises(TypeError, match="Dict and Tuple observations are not supported"):
        MADDPG("MlpPolicy", ToyEnv(obs_space=space))


def test_single_agent_gymnasium_env():
    with pytest.raises(TypeError, match="single-agent gymnasium env.*TD3"):
        MADDPG("MlpPolicy", gym.make("Pendulum-v1"))


def test_single_agent_vec_env():
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

    with pytest.raises(TypeError, match="single-agent VecEnv"):
        MADDPG("MlpPolicy", sb3_make_vec_env("Pendulum-v1"))


def test_agents_leaving_mid_episode():
    model = MADDPG("MlpPolicy", ToyEnv(leave_at=3), **TINY)
    with pytest.raises(ValueError, match=r"Agents \['agent_0'\] left the episode.*black_death_v3"):
        model.learn(20)


def test_mismatched_spaces_at_load(tmp_path):
    MADDPG("MlpPolicy", spread(3), **TINY).save(tmp_path / "model")
    with pytest.raises(ValueError, match="Observation spaces do not match"):
        MADDPG.load(tmp_path / "model", env=tag())


def test_mismatched_agents_same_spaces(tmp_path):
    # Same per-slot spaces, other number of agents: caught by the agent layout check.
    MADDPG("MlpPolicy", ToyEnv(n_agents=2), **TINY).save(tmp_path / "model")
    with pytest.raises(ValueError, match="3 agents.*built for 2 agents"):
        MADDPG.load(tmp_path / "model", env=ToyEnv(n_agents=3))
    model = MADDPG.load(tmp_path / "model", env=ToyEnv(n_agents=2))
    with pytest.raises(ValueError, match="3 agents.*built for 2 agents"):
        model.set_env(make_vec_env(lambda: ToyEnv(n_agents=3), n_envs=1))


def test_mismatched_spaces_at_set_env():
    model = MADDPG_L("MlpPolicy", spread(3), **TINY)
    with pytest.raises(ValueError, match="The env has 4 agents.*but the model was built for 3 agents"):
        model.set_env(tag())


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"epsilon": 1.5}, "epsilon"),
        ({"noise_rate": -0.1}, "noise_rate"),
        ({"replay_buffer_class": object}, "replay_buffer_class"),
    ],
)
def test_bad_hyperparameters(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        MADDPG("MlpPolicy", spread(), **kwargs)


def test_bad_observation_shape_to_predict():
    model = MADDPG("MlpPolicy", spread(), **TINY)
    with pytest.raises(ValueError, match="does not fit 3 agents"):
        model.predict(np.zeros((3, 7), np.float32))
