"""The rl-zoo workflow: ``python -m sb3_marl.train`` / ``enjoy``, the shipped hyperparameter files, optuna, plots."""

import argparse
import os
import pickle
import re
import subprocess
import sys
from pathlib import Path

import imageio.v2 as imageio
import matplotlib
import numpy as np
import optuna
import pandas as pd
import pytest
import torch as th
import yaml
from stable_baselines3.common.monitor import load_results

from sb3_marl import FACMAC
from sb3_marl.common.env_util import make_vec_env
from sb3_marl.study import load_study
from sb3_marl.zoo import ALGOS, HYPERPARAMS_DIR, SEQUENCE_ALGOS, register_env
from sb3_marl.zoo.enjoy import enjoy
from sb3_marl.zoo.hyperparams_opt import NET_ARCHS
from sb3_marl.zoo.plot import plot_curves
from sb3_marl.zoo.rl_zoo3_compat import MultiAgentExperimentManager
from sb3_marl.zoo.train import train, zoo_patched

matplotlib.use("Agg")

# A few hundred steps of 25-step episodes, updates from step 100
TINY = ["-n", "300", "--eval-freq", "150", "--eval-episodes", "2", "--save-freq", "150"]
TINY_PARAMS = ["-params", "learning_starts:100", "batch_size:32", "policy_kwargs:dict(net_arch=[16, 16])"]
TINY_PARAMS += ["env_kwargs:dict(max_cycles=25)"]
RUNS = [("maddpg", "spread-3a"), ("maddpg_lstm", "predator-prey")]


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> Path:
    """Two seeds of each run in ``RUNS``, trained with the command line into one log folder."""
    folder = tmp_path_factory.mktemp("logs")
    for algo, env in RUNS:
        for seed in (1, 2):
            argv = ["--algo", algo, "--env", env, "-f", str(folder), "--seed", str(seed), *TINY]
            train([*argv, "-tb", str(folder / "tb"), *TINY_PARAMS])
    return folder


@pytest.mark.parametrize("algo, env", RUNS)
def test_train_writes_rl_zoo_layout(logs: Path, algo: str, env: str):
    for run in (1, 2):
        path = logs / algo / f"{env}_{run}"
        for name in [f"{env}.zip", "best_model.zip", "rl_model_150_steps.zip", "rl_model_300_steps.zip", "evaluations.npz"]:
            assert (path / name).is_file(), name
        for name in ["config.yml", "args.yml", "command.txt"]:
            assert (path / env / name).is_file(), name
        config = yaml.load((path / env / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
        assert config["batch_size"] == 32 and config["n_timesteps"] == 2e6  # the file's entry, with -params over it
        # The monitor file: 300 steps of 25-step episodes, team return = sum of the agents'
        episodes = load_results(str(path))
        assert len(episodes) == 12 and (episodes["l"] == 25).all()
        agent_columns = [column for column in episodes.columns if column.startswith("r_")]
        assert len(agent_columns) == 3
        np.testing.assert_allclose(episodes["r"], episodes[agent_columns].sum(axis=1), rtol=1e-5)
        # --eval-episodes 2 runs two env episodes, each counted once, with every agent's return beside the team's
        evaluations = np.load(path / "evaluations.npz")
        assert list(evaluations["timesteps"]) == [150, 300]
        assert evaluations["results"].shape == (2, 2) and evaluations["agent_results"].shape == (2, 2, 3)
        np.testing.assert_allclose(evaluations["agent_results"].sum(axis=2), evaluations["results"], rtol=1e-5)
    assert any((logs / "tb" / env).glob(f"{ALGOS[algo].__name__}_*/events.out.tfevents.*"))


@pytest.mark.parametrize("algo, env", RUNS)
def test_enjoy_plays_the_latest_run(logs: Path, algo: str, env: str, capsys):
    result = enjoy(["--algo", algo, "--env", env, "-f", str(logs), "-n", "3", "--no-render"])
    out = capsys.readouterr().out
    assert f"{algo}/{env}_2/{env}.zip" in out  # the latest run
    episodes = [float(value) for value in re.findall(r"Episode \d+: team return (-?[\d.]+), length 25", out)]
    assert len(episodes) == 3
    mean = float(re.search(r"Mean team return: (-?[\d.]+) \+/- ([\d.]+)", out).group(1))
    assert mean == pytest.approx(np.mean(episodes), abs=0.01)
    agents = dict(re.findall(r"(\w+) (-?[\d.]+)", out.split("Mean agent returns:")[1].splitlines()[0]))
    assert len(agents) == 3
    assert sum(float(value) for value in agents.values()) == pytest.approx(mean, abs=0.05)
    assert result["team_returns"] == pytest.approx(episodes, abs=0.01)


def test_enjoy_records_a_gif_and_an_mp4(logs: Path, tmp_path: Path):
    base = ["--algo", "maddpg_lstm", "--env", "predator-prey", "-f", str(logs), "--exp-id", "1", "-n", "1"]
    gif = enjoy([*base, "--record", "--load-best"])["video"]
    assert gif == str(logs / "maddpg_lstm" / "predator-prey_1" / "videos" / "best-model-maddpg_lstm-predator-prey.gif")

    frames = imageio.mimread(gif)
    assert len(frames) == 25 and frames[0].shape[:2] == (600, 600)
    mp4 = tmp_path / "play.mp4"
    enjoy([*base, "--record", str(mp4), "--load-checkpoint", "150"])
    assert mp4.stat().st_size > 1000
    with pytest.raises(ValueError, match="gif or an .mp4"):
        enjoy([*base, "--record", str(tmp_path / "play.avi")])


def test_rl_zoo_plots_read_the_logs(logs: Path, tmp_path: Path, monkeypatch):
    import matplotlib.pyplot as plt
    from rl_zoo3.plots import all_plots, plot_from_file, plot_train

    # plot_train: the training curve of every run, from the monitor files
    monkeypatch.setattr(plt, "show", lambda: None)
    plt.close("all")
    monkeypatch.setattr(sys, "argv", ["plot_train", "-a", "maddpg", "-e", "spread-3a", "-f", str(logs), "-w", "4"])
    plot_train()
    labels = sorted(line.get_label() for line in plt.gca().get_lines())
    assert labels == ["spread-3a_1", "spread-3a_2"]
    assert max(plt.gca().get_lines()[0].get_xdata()) == 300  # x: env steps (episode lengths summed)
    # all_plots: the evaluations of both seeds, aggregated; plot_from_file draws them
    output = tmp_path / "results"
    argv = ["all_plots", "-a", "maddpg", "maddpg_lstm", "-e", "spread-3a", "predator-prey", "-f", str(logs), "--no-display"]
    monkeypatch.setattr(sys, "argv", [*argv, "-o", str(output), "-max", "300"])
    all_plots()
    with open(f"{output}.pkl", "rb") as file:
        results = pickle.load(file)
    curve = results["spread-3a"][f"MADDPG-{logs}"]
    assert list(curve["timesteps"]) == [150, 300] and len(curve["last_evals"]) == 2
    assert f"MADDPG_LSTM-{logs}" in results["predator-prey"]
    argv = ["plot_from_file", "-i", f"{output}.pkl", "--keep-envs", "spread-3a", "-o", str(tmp_path / "curves")]
    argv += ["--format", "png"]
    monkeypatch.setattr(sys, "argv", argv)
    plot_from_file()
    assert (tmp_path / "curves").stat().st_size > 1000
    # Our saver for the curves (plot_from_file only shows them)
    assert plot_curves(f"{output}.pkl", str(tmp_path / "curves.png")) == ["spread-3a", "predator-prey"]
    assert imageio.imread(tmp_path / "curves.png").shape[1] == 2 * 5 * 120  # two panels of 5 inches at 120 dpi


@pytest.mark.slow
def test_optuna_workers_share_one_storage(tmp_path: Path):
    storage = tmp_path / "study.log"
    command = [sys.executable, "-m", "sb3_marl.train", "--algo", "maddpg", "--env", "spread-3a", "-optimize"]
    command += ["--storage", str(storage), "--study-name", "tiny", "--n-trials", "2", "-n", "100", "--n-evaluations", "1"]
    command += ["--eval-episodes", "1", "--no-optim-plots", "--sampler", "random", "--pruner", "none", "--seed", "3"]
    command += ["-f", str(tmp_path / "logs"), "-params", "learning_starts:50", "env_kwargs:dict(max_cycles=25)"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    workers = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env) for _ in range(2)]
    outputs = [worker.communicate(timeout=300)[0].decode() for worker in workers]
    for worker, output in zip(workers, outputs, strict=True):
        assert worker.returncode == 0, output[-3000:]
    study = optuna.load_study(
        study_name="tiny", storage=optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(storage)))
    )
    complete = [trial for trial in study.trials if trial.state == optuna.trial.TrialState.COMPLETE]
    assert len(complete) >= 4
    assert len({trial.user_attrs["worker"] for trial in complete}) == 2  # both workers contributed
    # Same --seed in both workers, yet their samplers proposed different trials
    assert len({trial.params["learning_rate"] for trial in complete}) == len(complete)
    assert all(np.isfinite(trial.value) for trial in complete)
    reports = list((tmp_path / "logs" / "maddpg").glob("report_spread-3a_*.csv"))
    assert reports and len(pd.read_csv(reports[0])) >= 2
    # A stored trial's hyperparameters train a run (trial 0 cannot be picked: rl_zoo3 tests `if trial_id`)
    train(["--algo", "maddpg", "--env", "spread-3a", "--storage", str(storage), "--study-name", "tiny", "--trial-id", "1"]
          + ["-n", "60", "--eval-freq", "-1", "-f", str(tmp_path / "best"), "-params", "learning_starts:50"])
    config_file = tmp_path / "best" / "maddpg" / "spread-3a_1" / "spread-3a" / "config.yml"
    config = yaml.load(config_file.read_text(), Loader=yaml.UnsafeLoader)
    assert config["learning_rate"] == study.trials[1].params["learning_rate"]
    assert config["policy_kwargs"]["net_arch"] == NET_ARCHS[study.trials[1].params["net_arch"]]


def _entries() -> list[tuple[str, str]]:
    entries = []
    for algo in ALGOS:
        with open(HYPERPARAMS_DIR / f"{algo}.yml") as file:
            # `default-discrete` is the anchor of the mpe2 ids' entries, which are tested themselves
            entries += [(algo, env) for env in yaml.safe_load(file) if env != "default-discrete"]
    return entries


#: the mpe2 ids with an entry (their own discrete actions) in every file; FACMAC's: team-reward spread only
MPE2_DISCRETE = {
    "simple_adversary_v3",
    "simple_crypto_v3",
    "simple_push_v3",
    "simple_reference_v3",
    "simple_speaker_listener_v4",
    "simple_spread_v4",
    "simple_tag_v4",
    "simple_world_comm_v3",
}


def test_every_algorithm_has_a_file_with_every_paper_scenario():
    entries = set(_entries())
    scenarios = ["predator-prey", "spread-3a", "spread-6a", "spread-9a", "tunnel", "simple-tunnel-3a", "simple-tunnel-6a"]
    for algo in ALGOS:
        team_only = algo.startswith("facmac")  # FACMAC refuses the individual rewards of simple-tunnel
        expected = [env for env in scenarios if not (team_only and env.startswith("simple-tunnel"))]
        discrete = {"simple_spread_v4"} if team_only else MPE2_DISCRETE
        assert {env for name, env in entries if name == algo} == {"default", *expected, *discrete}


@pytest.mark.slow
@pytest.mark.parametrize("algo, env", _entries())
def test_every_hyperparameter_entry_constructs_its_model(algo: str, env: str, tmp_path: Path):
    env_id = "simple_formation_v2" if env == "default" else env  # an mpe2 id without an entry of its own
    args = argparse.Namespace(algo=algo, env=env_id)
    with zoo_patched():
        manager = MultiAgentExperimentManager(args, algo, env_id, str(tmp_path), eval_freq=-1, n_timesteps=-1)
        model, _ = manager.setup_experiment()
    assert isinstance(model, ALGOS[algo]) and manager.n_timesteps == 2_000_000
    with open(HYPERPARAMS_DIR / f"{algo}.yml") as file:
        entry = yaml.safe_load(file)[env]
    assert model.batch_size == entry["batch_size"] and model.learning_starts == entry["learning_starts"]
    assert model.policy.critic.optimizer.param_groups[0]["lr"] == entry["critic_learning_rate"]
    assert model.policy.actor.optimizer.param_groups[0]["lr"] == entry["learning_rate"]
    assert (model.seq_len or 1) == entry.get("seq_len", 1)
    assert type(model.policy) is model.policy_aliases[entry["policy"]]
    assert model.agent_layout.discrete == (env in MPE2_DISCRETE)
    if isinstance(model, FACMAC):  # the paper's FACMAC variants (Figs. 5 and 6) are their files' settings
        assert (model.utilities, model.mixer_start) == (entry.get("utilities", "direct"), entry.get("mixer_start", 0))
    model.env.close()


def test_unknown_env_and_env_wrappers_are_clear_errors(tmp_path: Path):
    with pytest.raises(ValueError, match="not found in gym registry"):
        train(["--algo", "maddpg", "--env", "no-such-env"])
    with pytest.raises(ValueError, match="Unknown env 'no-such-env'"):
        make_vec_env("no-such-env")
    conf = tmp_path / "conf.yml"
    conf.write_text("spread-3a:\n  n_timesteps: 100\n  policy: MlpPolicy\n  frame_stack: 2\n")
    with pytest.raises(ValueError, match="frame_stack"):
        train(["--algo", "maddpg", "--env", "spread-3a", "-f", str(tmp_path), "-conf", str(conf)])
    with pytest.raises(ValueError, match="--vec-env subproc is not supported"):
        train(["--algo", "maddpg", "--env", "spread-3a", "-f", str(tmp_path), "--vec-env", "subproc"])


def test_registered_user_env_trains(tmp_path: Path):
    from conftest import team_spread

    register_env("my-team-spread", lambda max_cycles=25: team_spread(2, max_cycles))
    argv = ["--algo", "facmac", "--env", "my-team-spread", "-f", str(tmp_path), "-n", "150", "--eval-freq", "-1"]
    train([*argv, *TINY_PARAMS[:3]])
    assert (tmp_path / "facmac" / "my-team-spread_1" / "my-team-spread.zip").is_file()


@pytest.mark.parametrize("algo, env, share", [("maddpg", "simple_tag_v4", "all"), ("facmac", "simple_spread_v4", "none")])
def test_mpe2_discrete_entry_trains(tmp_path: Path, algo: str, env: str, share: str):
    policy_kwargs = f"policy_kwargs:dict(net_arch=[16], gumbel_temperature=0.5, share_parameters='{share}')"
    params = ["-params", "learning_starts:50", "batch_size:16", policy_kwargs]
    argv = ["--algo", algo, "--env", env, "-f", str(tmp_path), "-n", "100", "--eval-freq", "50", "--eval-episodes", "1"]
    train([*argv, *params])
    model = ALGOS[algo].load(tmp_path / algo / f"{env}_1" / f"{env}.zip")
    assert model.agent_layout.discrete and model.policy.gumbel_temperature == 0.5
    assert model.policy.share_parameters == share and model.policy.actor_groups.shared == (share == "all")
    evaluations = np.load(tmp_path / algo / f"{env}_1" / "evaluations.npz")
    assert evaluations["results"].shape == (2, 1) and np.isfinite(evaluations["results"]).all()


def test_progress_bar_counts_env_steps(tmp_path: Path):
    from sb3_marl.common.callbacks import EnvStepProgressBarCallback, ProgressCSVCallback, TrainingCheckpointCallback

    args = argparse.Namespace(algo="maddpg", env="spread-3a")
    with zoo_patched():
        manager = MultiAgentExperimentManager(args, "maddpg", "spread-3a", str(tmp_path), eval_freq=-1, show_progress=True)
        manager.setup_experiment()
    # and the paper's 2M-step run gets training checkpoints by default, and every run its progress.csv
    callbacks = [EnvStepProgressBarCallback, TrainingCheckpointCallback, ProgressCSVCallback]
    assert [type(callback) for callback in manager.callbacks] == callbacks


def test_continue_training_from_a_saved_run(logs: Path, tmp_path: Path):
    trained = logs / "maddpg_lstm" / "predator-prey_1" / "predator-prey.zip"
    argv = ["--algo", "maddpg_lstm", "--env", "predator-prey", "-f", str(tmp_path), "-n", "150", "--eval-freq", "-1"]
    train([*argv, "-i", str(trained), *TINY_PARAMS])
    before = ALGOS["maddpg_lstm"].load(trained)
    continued = ALGOS["maddpg_lstm"].load(tmp_path / "maddpg_lstm" / "predator-prey_1" / "predator-prey.zip")
    # rl-zoo restarts the step count and the (unsaved) replay buffer, so the 50 steps past learning_starts=100
    # make 50 updates: on top of the loaded model's 200 (300 steps), not from a fresh model
    assert continued.num_timesteps == 150 and continued.seq_len == 3
    assert before._n_updates == 200 and continued._n_updates == before._n_updates + 50
    adam_steps = [model.critic.optimizer.state_dict()["state"][0]["step"].item() for model in (before, continued)]
    assert adam_steps == [200, 250]
    params, continued_params = before.get_parameters()["policy"], continued.get_parameters()["policy"]
    assert params.keys() == continued_params.keys()
    assert [key for key in params if th.equal(params[key], continued_params[key])] == []  # every network learned


@pytest.mark.parametrize("algo", list(ALGOS))
def test_sampled_hyperparameters_construct_the_model(algo: str):
    from sb3_marl.zoo.hyperparams_opt import HYPERPARAMS_CONVERTER, HYPERPARAMS_SAMPLER

    trial = optuna.trial.FixedTrial(
        {"learning_rate": 3e-4, "critic_learning_rate": 3e-3, "batch_size": 64, "tau": 0.02, "gamma": 0.98,
         "epsilon": 0.2, "noise_rate": 0.05, "net_arch": "big", "seq_len": 10}
    )
    sampled = HYPERPARAMS_SAMPLER[algo](trial, 5, 1, {})
    assert sampled == HYPERPARAMS_CONVERTER[algo](trial.params)  # what --trial-id reloads
    policy = "LstmPolicy" if "seq_len" in sampled else "MlpPolicy"
    model = ALGOS[algo](policy, "spread-3a", learning_starts=10, **sampled)
    assert model.policy_kwargs["net_arch"] == [256, 256] and model.batch_size == 64
    assert model.policy.critic.optimizer.param_groups[0]["lr"] == 3e-3
    assert (model.seq_len == 10) == (algo in SEQUENCE_ALGOS)
    model.learn(20)


def test_every_rl_zoo3_name_we_use_exists():
    # A release of rl_zoo3 that renames one of these fails here, not in a user's run.
    import importlib
    import inspect

    from rl_zoo3.exp_manager import ExperimentManager

    from sb3_marl.zoo import rl_zoo3_compat

    for module_name in ("rl_zoo3.train", "rl_zoo3.exp_manager"):
        module = importlib.import_module(module_name)
        missing = [name for name in rl_zoo3_compat.USED_NAMES[module_name] if not hasattr(module, name)]
        assert missing == [], f"{module_name} lacks {missing}"
    assert {(module.__name__, name) for module, name, _, _ in rl_zoo3_compat.PATCHES} <= {
        (module, name) for module in ("rl_zoo3.train", "rl_zoo3.exp_manager") for name in rl_zoo3_compat.USED_NAMES[module]
    }
    methods = rl_zoo3_compat.USED_NAMES["ExperimentManager methods"]
    assert [name for name in methods if not callable(getattr(ExperimentManager, name, None))] == []
    # Every method we override is in the list, so the list cannot fall behind the code
    overridden = {name for name in vars(rl_zoo3_compat.MultiAgentExperimentManager) if name in vars(ExperimentManager)}
    assert {name for name in overridden if not name.startswith("__")} <= set(methods)
    # Instance attributes: set in ExperimentManager.__init__ (read off its source, not a built instance)
    source = inspect.getsource(ExperimentManager.__init__)
    attributes = rl_zoo3_compat.USED_NAMES["ExperimentManager attributes"]
    assert [name for name in attributes if not re.search(rf"self\.{name}\b(: [^=\n]+)? = ", source)] == []
    # The callbacks we patch in are built by rl_zoo3 with the arguments our classes take
    for module, name, _, _ in rl_zoo3_compat.PATCHES:
        assert name in inspect.getsource(module), f"{module.__name__} no longer uses {name}"


def test_train_help_lists_our_flags_then_rl_zoo3s(capsys):
    with pytest.raises(SystemExit):
        train(["--help"])
    out = capsys.readouterr().out
    for flag in ("--resume [PATH]", "--checkpoint-freq N", "--checkpoint-keep K", "-conf reference"):
        assert flag in out, flag
    assert out.index("--checkpoint-keep K") < out.index("--eval-freq")  # rl_zoo3's own flags follow
    assert "maddpg_gru" in out


def test_the_learn_set_is_the_learn_study_setting(tmp_path: Path):
    """``-conf learn`` trains what the study ``learn`` trained: the paper's entry at the study's budget and params."""
    study = load_study("learn")
    paper = yaml.safe_load((HYPERPARAMS_DIR / "matd3.yml").read_text())
    shipped = yaml.safe_load((HYPERPARAMS_DIR / "learn" / "matd3.yml").read_text())
    trained = [cell for cell in study.cells if cell.label == "matd3"]
    assert sorted(cell.env for cell in trained) == sorted(env for env in shipped if env != "default")
    for cell in trained:
        expected = {**paper[cell.env], "n_timesteps": study.n_timesteps, "learning_starts": study.learning_starts,
                    **cell.params}
        assert shipped[cell.env] == expected, cell.env
    args = argparse.Namespace(algo="matd3", env="spread-6a")
    with zoo_patched():
        manager = MultiAgentExperimentManager(args, "matd3", "spread-6a", str(tmp_path), eval_freq=-1,
                                              n_timesteps=-1, config="learn")
        model, _ = manager.setup_experiment()
    assert manager.n_timesteps == 300_000
    assert (model.learning_starts, model.batch_size, model.gamma) == (15_000, 32, 0.95)
    assert model.critic_learning_rate(1.0) == 1e-2
    model.env.close()
