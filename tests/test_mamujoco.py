"""Multi-Agent MuJoCo by name: construction, learning, save/load, returns on the published scale, no warnings."""

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import TINY

from sb3_marl import FACMAC, IDDPG, MADDPG, MADDPG_L, MATD3, evaluate_policy
from sb3_marl.envs import list_envs, make_vec_env
from sb3_marl.study.report import finished_curves
from sb3_marl.study.runner import run_task, tasks
from sb3_marl.study.spec import parse_study
from sb3_marl.zoo import HYPERPARAMS_DIR
from sb3_marl.zoo.rl_zoo3_compat import MultiAgentExperimentManager
from sb3_marl.zoo.train import zoo_patched

gymnasium_robotics = pytest.importorskip(
    "gymnasium_robotics", reason='Multi-Agent MuJoCo needs the mujoco extra: pip install -e ".[mujoco]"'
)

TASKS = ["mamujoco:HalfCheetah-2x3", "mamujoco:Hopper-3x1"]
SHORT = {"max_episode_steps": 50}  # short episodes: the tests see several


def test_a_missing_extra_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium_robotics", None)  # as if it were not installed
    with pytest.raises(ImportError, match=r'pip install -e "\.\[mujoco\]"'):
        make_vec_env("mamujoco:HalfCheetah-2x3")


def test_the_tasks_are_registered_and_build_without_a_warning_of_ours_or_sb3s():
    assert {"mamujoco:HalfCheetah-2x3", "mamujoco:Hopper-3x1", "mamujoco:Ant-2x4", "mamujoco:Humanoid-9_8"} <= set(
        list_envs()
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = make_vec_env("mamujoco:HalfCheetah-2x3", n_copies=2, seed=0, env_kwargs={"agent_obsk": 0})
        env.reset()
    ours = [str(w.message) for w in caught if "stable_baselines3" in w.filename or "sb3_marl" in w.filename]
    assert ours == []
    assert env.layout.n_agents == 2 and env.layout.state_dim == 17 and env.agent_reduction == "mean"


def test_the_episode_return_is_the_team_rewards_once():
    env = make_vec_env("mamujoco:HalfCheetah-2x3", seed=0, env_kwargs=SHORT)  # it never terminates early
    model = MADDPG("MlpPolicy", env, seed=0, **TINY)
    env.seed(0)
    returns, lengths, per_agent = evaluate_policy(model, env, n_eval_episodes=2, return_episode_rewards=True,
                                                  return_agent_rewards=True)
    # every agent gets the robot's reward: each agent's return, the mean, is the return; the sum is twice it
    for i, value in enumerate(returns):
        assert value == pytest.approx(per_agent["agent_0"][i]) == pytest.approx(per_agent["agent_1"][i])
    env.seed(0)
    summed, _ = evaluate_policy(model, env, n_eval_episodes=2, return_episode_rewards=True, agent_reduction="sum")
    assert lengths == [50, 50] and summed == pytest.approx([2 * value for value in returns])
    assert make_vec_env("spread-3a").agent_reduction == "sum"  # the paper's scenarios keep the team's total


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("algo", [MADDPG, MADDPG_L, IDDPG, MATD3, FACMAC])
def test_every_algorithm_learns_saves_and_predicts(tmp_path, algo, task):
    env = make_vec_env(task, seed=0, env_kwargs=SHORT)
    model = algo("MlpPolicy", env, seed=0, n_steps=3, **{**TINY, "learning_starts": 100}).learn(300)
    assert model.num_timesteps == 300 and np.isfinite(model.logger.name_to_value["train/critic_loss"])
    model.save(tmp_path / "model")
    loaded = algo.load(tmp_path / "model")
    obs = make_vec_env(task, seed=3, env_kwargs=SHORT).reset()
    np.testing.assert_array_equal(loaded.predict(obs)[0], model.predict(obs)[0])


def _mujoco_entries() -> list[tuple[str, str]]:
    entries = []
    for file in sorted((HYPERPARAMS_DIR / "mujoco").glob("*.yml")):
        entries += [(file.stem, env) for env in yaml.safe_load(file.read_text()) if env != "default"]
    return entries


@pytest.mark.slow
@pytest.mark.parametrize("algo, env", _mujoco_entries())
def test_every_mujoco_entry_constructs_its_model(algo: str, env: str, tmp_path: Path):
    args = argparse.Namespace(algo=algo, env=env)
    with zoo_patched():
        manager = MultiAgentExperimentManager(args, algo, env, str(tmp_path), eval_freq=-1, n_timesteps=-1,
                                              config="mujoco")
        model, _ = manager.setup_experiment()
    entry = yaml.safe_load((HYPERPARAMS_DIR / "mujoco" / f"{algo}.yml").read_text())[env]
    assert manager.n_timesteps == 1_000_000 and model.gamma == 0.99
    assert (model.batch_size, model.n_steps, model.tau) == (entry["batch_size"], entry.get("n_steps", 1), entry["tau"])
    assert model.replay_buffer.n_steps == entry.get("n_steps", 1)
    assert model.env.agent_reduction == "mean"
    model.env.close()


def test_a_study_run_on_a_task_named_with_its_module_finishes(tmp_path: Path):
    """The zoo names a ``mamujoco:`` run's folder and model without the prefix; the study finds them there."""
    study = parse_study({
        "name": "tiny-mujoco", "description": "One cell, one seed, a few hundred steps.", "seeds": [0],
        "budget": {"n_timesteps": 300, "learning_starts": 100}, "evaluation": {"freq": 150, "episodes": 1},
        "cells": [{"algo": "maddpg", "env": "mamujoco:HalfCheetah-2x3", "conf": "mujoco",
                   "params": {"batch_size": 32, "policy_kwargs": {"net_arch": [16, 16]}, "env_kwargs": SHORT}}],
        "claims": [],
    })
    (task,) = tasks(study, tmp_path)
    assert task.run_folder.name == "HalfCheetah-2x3_1"
    assert run_task(study, task, max_retries=0) == "done"
    (curve,) = finished_curves(study, tmp_path)[("maddpg", "mamujoco:HalfCheetah-2x3")].values()
    assert list(curve.steps) == [150, 300]
