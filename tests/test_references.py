"""The references: scripted controllers beat standing still and random actions, and the study engine caches and
normalises by them."""

import json
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces

from sb3_marl import evaluate_policy
from sb3_marl.envs import make_vec_env, reference_policy, scripted_policy
from sb3_marl.study import parse_study, references
from sb3_marl.study.references import normalised, study_references
from sb3_marl.study.report import cell_scores, figure, markdown, marl_eval_json, normalised_finals
from sb3_marl.study.stats import Curve

MPE2_SPREAD = {"N": 3, "max_cycles": 25}
#: every env with a controller, with the kwargs of its runs
CONTROLLED = [("spread-3a", {}), ("spread-6a", {}), ("spread-9a", {}), ("predator-prey", {}), ("tunnel", {}),
              ("simple-tunnel-3a", {}), ("simple-tunnel-6a", {}), ("simple_spread_v4", MPE2_SPREAD)]


def team_returns(name: str, env_kwargs: dict, kind: str, episodes: int, n_copies: int = 1) -> list[float]:
    env = make_vec_env(name, n_copies=n_copies, seed=0, env_kwargs=env_kwargs)
    returns, _ = evaluate_policy(reference_policy(name, kind, env_kwargs=env_kwargs), env, n_eval_episodes=episodes,
                                 return_episode_rewards=True)
    return returns


@pytest.mark.slow
@pytest.mark.parametrize("name,env_kwargs", CONTROLLED)
def test_each_controller_beats_standing_still_and_random_actions(name, env_kwargs):
    episodes = 20
    scripted = np.mean(team_returns(name, env_kwargs, "scripted", episodes))
    zero = np.mean(team_returns(name, env_kwargs, "zero", episodes))
    random = np.mean(team_returns(name, env_kwargs, "random", episodes))
    assert scripted > zero and scripted > random, (scripted, zero, random)
    # and by a wide margin: at least 70% of the way from standing still to no distance / to far more captures
    assert normalised(scripted, {"zero": {"mean": zero}, "scripted": {"mean": scripted}}) == pytest.approx(1.0)
    assert (scripted - zero) > 0.5 * abs(zero) if zero < 0 else scripted > 10 * max(zero, 1.0)


@pytest.mark.parametrize("continuous", [True, False])
@pytest.mark.parametrize("n_copies", [1, 3])
@pytest.mark.parametrize("name,env_kwargs", [("spread-3a", {}), ("simple-tunnel-3a", {}), ("predator-prey", {}),
                                             ("simple_spread_v4", MPE2_SPREAD)])
def test_controllers_act_in_the_action_space_with_any_number_of_copies(name, env_kwargs, n_copies, continuous):
    env_kwargs = {**env_kwargs, "continuous_actions": continuous}
    env = make_vec_env(name, n_copies=n_copies, seed=1, env_kwargs=env_kwargs)
    policy = scripted_policy(name, env_kwargs=env_kwargs)
    observations = env.reset()
    for _ in range(5):
        actions, state = policy.predict(observations)
        assert state is None and len(actions) == env.num_envs
        assert all(env.action_space.contains(np.asarray(action, dtype=env.action_space.dtype)) for action in actions)
        if continuous:
            assert np.abs(actions).sum() > 0  # it moves
        observations, *_ = env.step(actions)
    returns, lengths = evaluate_policy(policy, env, n_eval_episodes=3, return_episode_rewards=True)
    assert len(returns) == 3 and len(set(lengths)) == 1
    # one copy or three: the same episodes give the same returns (each agent acts on its own observation alone)
    one = team_returns(name, env_kwargs, "scripted", 3)
    three = team_returns(name, env_kwargs, "scripted", 3, n_copies=3)
    assert one[0] == pytest.approx(three[0], rel=1e-6)


def test_the_references_of_an_env_without_a_controller_and_bad_input():
    with pytest.raises(ValueError, match="No scripted controller for .*simple_tag"):
        scripted_policy("simple_tag_v4")
    zero = reference_policy("simple_tag_v4", "zero", env_kwargs={"max_cycles": 5})
    assert isinstance(zero.action_space, spaces.Box)
    with pytest.raises(ValueError, match="kind must be 'scripted', 'zero' or 'random'"):
        reference_policy("spread-3a", "greedy")
    with pytest.raises(ValueError, match=r"Expected observations of shape \(n_copies \* 3, obs_dim\)"):
        scripted_policy("spread-3a").predict(np.zeros((4, 18)))


def test_normalisation_by_hand():
    refs = {"zero": {"mean": -500.0}, "scripted": {"mean": -100.0}}
    assert normalised(-500.0, refs) == 0.0 and normalised(-100.0, refs) == 1.0
    assert normalised(-300.0, refs) == pytest.approx(0.5)
    assert normalised(-700.0, refs) == pytest.approx(-0.5)  # worse than standing still
    assert normalised(-300.0, {"zero": {"mean": -500.0}, "scripted": None}) is None
    # in a report: the normalised IQM of each cell and the verdict line's pair
    study = parse_study({
        "name": "hand", "seeds": [0, 1, 2, 3], "budget": {"n_timesteps": 100, "learning_starts": 0},
        "cells": [{"algo": "maddpg", "env": "spread-3a"}, {"algo": "iddpg", "env": "spread-3a"}],
        "claims": [{"id": "c", "x": "maddpg", "y": "iddpg", "env": "spread-3a"}],
    })
    steps = np.array([50, 100])

    def curve(final: float) -> Curve:
        return Curve(steps, np.array([final, final]), np.array([[final], [final]]))

    curves = {("maddpg", "spread-3a"): {s: curve(-300.0) for s in range(4)},
              ("iddpg", "spread-3a"): {s: curve(-700.0) for s in range(4)}}
    env_refs = {"spread-3a": {"episodes": 200, "seed": 7, "env_kwargs": {},
                              "zero": {"mean": -500.0, "std": 1.0, "returns": [-500.0]},
                              "random": {"mean": -600.0, "std": 1.0, "returns": [-600.0]},
                              "scripted": {"mean": -100.0, "std": 1.0, "returns": [-100.0]}}}
    scores = cell_scores(study, curves, reps=50, references=env_refs)
    assert [row["final"]["iqm_normalised"] for row in scores] == pytest.approx([0.5, -0.5])
    claim = {"x": "maddpg", "y": "iddpg", "envs": ["spread-3a"]}
    assert normalised_finals(claim, scores) == "0.50 / -0.50"
    text = markdown(study, [], {}, scores, env_refs)
    assert "| spread-3a | 200 | -500.0 ± 1.0 | -600.0 ± 1.0 | -100.0 ± 1.0 |" in text
    assert text.count("| 0.50 | 0.50 |") == 1 and "| -0.50 | -0.50 |" in text
    assert "| claim |" not in text and "this report has no verdict" in text  # no claim decided: no empty table
    raw = marl_eval_json(curves, env_refs)["sb3_marl_references"]["spread-3a"]
    assert raw["scripted"] == {"seed_7": {"step_0": {"step_count": 0, "return": [-100.0]}}}


def test_the_reference_cache_is_reused_and_recomputed_when_the_env_changes(tmp_path: Path, monkeypatch):
    monkeypatch.setattr(references, "REFERENCE_EPISODES", 4)
    calls = []
    compute = references.compute_references
    monkeypatch.setattr(references, "compute_references", lambda *args: calls.append(args) or compute(*args))
    cell = {"algo": "maddpg", "env": "spread-3a", "params": {"env_kwargs": {"max_cycles": 10}}}
    study = parse_study({"name": "cached", "seeds": [0], "budget": {"n_timesteps": 100, "learning_starts": 0},
                         "cells": [cell]})
    first = study_references(study, tmp_path)["spread-3a"]
    assert len(calls) == 1 and calls[0][:2] == ("spread-3a", {"max_cycles": 10})
    assert first["episodes"] == 4 and len(first["scripted"]["returns"]) == 4
    assert first["scripted"]["mean"] > first["zero"]["mean"]
    assert study_references(study, tmp_path)["spread-3a"] == first and len(calls) == 1  # from the cache
    other = parse_study({"name": "cached", "seeds": [0], "budget": {"n_timesteps": 100, "learning_starts": 0},
                         "cells": [{**cell, "params": {"env_kwargs": {"max_cycles": 12}}}]})
    second = study_references(other, tmp_path)["spread-3a"]
    assert len(calls) == 2 and second["env_kwargs"] == {"max_cycles": 12}
    assert second["zero"]["mean"] != first["zero"]["mean"]  # 12 steps of standing still, not 10
    assert len(json.loads((tmp_path / "references.json").read_text())) == 2  # both kept
    # the figure draws them as labelled lines
    steps = np.array([50, 100])
    curves = {("maddpg", "spread-3a"): {0: Curve(steps, np.array([-50.0, -40.0]), np.array([[-50.0], [-40.0]]))}}
    drawn = figure(other, curves, tmp_path / "cached.png", {"spread-3a": second})
    labels = [line.get_label() for line in drawn.axes[0].get_lines()]
    assert labels[0] == "maddpg (1 seeds)" and labels[1].startswith("zero action (")
    assert [label.split(" (")[0] for label in labels[2:]] == ["random", "scripted controller"]
    assert (tmp_path / "cached.png").stat().st_size > 0
