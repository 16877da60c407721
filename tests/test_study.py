"""The study engine: study files, the local executor (a killed worker's run resumes), statistics, the report."""

import contextlib
import json
import os
import re
import signal
import socket
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch as th
import yaml

from sb3_marl import MADDPG
from sb3_marl.study import load_study, parse_study, runner, shipped_studies
from sb3_marl.study.__main__ import main
from sb3_marl.study.report import figure, write_report
from sb3_marl.study.runner import Task, prepare_folder, run_local, run_task, status, task_state, tasks
from sb3_marl.study.stats import (
    Curve,
    interval_estimates,
    load_curve,
    probability_of_improvement,
    trend_of_improvement,
    verdict,
)

TINY_PARAMS = {"batch_size": 32, "policy_kwargs": {"net_arch": [16, 16]}, "env_kwargs": {"max_cycles": 25}}
TINY_STUDY = {
    "name": "tiny",
    "description": "Two algorithms, two seeds, a few hundred steps.",
    "seeds": [0, 1],
    "budget": {"n_timesteps": 300, "learning_starts": 50},
    "evaluation": {"freq": 100, "episodes": 2},
    "checkpoint_freq": 100,
    "cells": [{"algo": "maddpg", "env": "spread-3a", "params": TINY_PARAMS},
              {"algo": "iddpg", "env": "spread-3a", "params": TINY_PARAMS}],
    "claims": [{"id": "c1", "finding": 1, "text": "MADDPG beats IDDPG", "x": "maddpg", "y": "iddpg", "env": "spread-3a"}],
}


# --- statistics against known answers ---------------------------------------------------------------------------


def test_iqm_is_the_mean_of_the_middle_half():
    scores = np.array([8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0])
    estimates = interval_estimates({"a": scores}, reps=200)["a"]
    assert estimates["iqm"] == pytest.approx(np.mean([3.0, 4.0, 5.0, 6.0]))  # 4.5, by hand
    assert estimates["mean"] == pytest.approx(4.5) and estimates["iqm_ci"][0] <= 4.5 <= estimates["iqm_ci"][1]


def test_verdicts_on_synthetic_scores():
    rng = np.random.default_rng(0)
    better, worse = rng.normal(10.0, 1.0, 5), rng.normal(0.0, 1.0, 5)
    same_a, same_b = rng.normal(0.0, 1.0, 5), rng.normal(0.0, 1.0, 5)
    p, interval = probability_of_improvement(better, worse)
    assert p == 1.0 and verdict(interval, 0.5, ">") == "confirmed"
    assert verdict(probability_of_improvement(worse, better)[1], 0.5, ">") == "refuted"
    assert verdict(probability_of_improvement(worse, better)[1], 0.5, "<") == "confirmed"
    assert verdict(probability_of_improvement(same_a, same_b)[1], 0.5, ">") == "inconclusive"
    # a trend: X's edge grows along three envs / stays level
    growing = [(rng.normal(mu, 1.0, 5), rng.normal(0.0, 1.0, 5)) for mu in (-5.0, 0.0, 5.0)]
    slope, interval, per_env = trend_of_improvement(growing, reps=500)
    assert slope > 0 and per_env[0] < 0.2 < 0.8 < per_env[2] and verdict(interval, 0.0, ">") == "confirmed"
    level = [(rng.normal(0.0, 1.0, 5), rng.normal(0.0, 1.0, 5)) for _ in range(3)]
    assert verdict(trend_of_improvement(level, reps=500)[1], 0.0, ">") == "inconclusive"


# --- study files ------------------------------------------------------------------------------------------------


def test_every_shipped_study_loads_and_tests_the_papers_findings():
    papers = ["fig10", "fig11", "fig12", "fig13", "fig4", "fig5", "fig6", "fig8"]
    assert [name for name in shipped_studies() if name in papers] == papers
    findings = set()
    for name in papers:
        study = load_study(name)
        assert study.n_timesteps == 2_000_000 and study.learning_starts == 100_000 and study.eval_freq == 1000
        findings |= {claim.finding for claim in study.claims}
    assert {1, 2, 3, 4, 5, 6} <= findings  # the paper's six findings
    reduced = load_study("fig4").with_budget(seeds=[0, 1, 2, 3, 4], n_timesteps=300_000, learning_starts=15_000)
    assert reduced.budget["n_timesteps"] == 300_000 and len(reduced.seeds) == 5


def test_this_projects_studies_say_they_are_not_the_papers():
    # the pilot and the studies at this project's settings run Figs. 4 and 8's reduced protocol, never the paper's
    ours = [name for name in shipped_studies() if "-" in name]
    assert "fig8-pilot" in ours
    for name in ours:
        study = load_study(name)
        assert "This project's" in study.description
        assert study.learning_starts == 15_000 and study.eval_freq == 5000 and study.eval_episodes == 20


def test_a_selection_of_cells_keeps_the_claims_it_decides():
    study = load_study("fig8")
    scaling = study.with_cells(["maddpg", "maddpg_l"])
    assert [cell.key for cell in scaling.cells] == [
        f"{label}/spread-{n}a" for n in (3, 6, 9) for label in ("maddpg", "maddpg_l")
    ]
    assert [claim.id for claim in scaling.claims] == ["fig8-spread-3a", "f3-spread-6a", "f3-spread-9a", "f3-grows"]
    one = study.with_cells(["maddpg_l/spread-9a", "maddpg/spread-9a", "maddpg/spread-9a"])
    assert [cell.key for cell in one.cells] == ["maddpg/spread-9a", "maddpg_l/spread-9a"]
    assert [claim.id for claim in one.claims] == ["f3-spread-9a"]
    assert study.with_cells(None) is study
    with pytest.raises(ValueError, match="no cell 'maddpg_x'.*maddpg_lstm/spread-9a"):
        study.with_cells(["maddpg_x"])


@pytest.mark.parametrize(
    "change,match",
    [
        ({"colour": "red"}, "unknown keys"),
        ({"claims": [{"id": "x", "x": "maddpg", "y": "matd3", "env": "spread-3a"}]}, "no cell 'matd3' on 'spread-3a'"),
        ({"claims": [{"id": "x", "type": "trend", "x": "maddpg", "y": "iddpg", "envs": ["spread-3a"]}]}, "two envs"),
        ({"seeds": []}, "at least one seed"),
        ({"cells": [{"algo": "maddpg", "env": "spread-3a", "result": "../x"}]}, r"cell 0: unknown keys \['result'\]"),
    ],
)
def test_bad_study_files(change, match):
    with pytest.raises(ValueError, match=match):
        parse_study({**TINY_STUDY, **change})


# --- the local executor and the report --------------------------------------------------------------------------


@pytest.mark.slow
def test_tiny_study_with_a_killed_worker_finishes_and_reports(tmp_path: Path):
    study_file = tmp_path / "tiny.yml"
    study_file.write_text(yaml.safe_dump(TINY_STUDY))
    study = load_study(str(study_file))
    folder = tmp_path / "results"
    result: dict = {}
    runner = threading.Thread(target=lambda: result.update(run_local(study, folder, workers=2)))
    runner.start()
    # Kill the first run's process once it has written a checkpoint: its worker retries it from there.
    victim = tasks(study, folder)[0]
    deadline = time.time() + 120
    while time.time() < deadline and not list(victim.run_folder.glob("checkpoint_*_steps.ckpt")):
        time.sleep(0.2)
    marker = json.loads(victim.marker("running").read_text())
    os.kill(marker["pid"], signal.SIGKILL)
    runner.join(timeout=300)
    assert result == {f"{cell}/spread-3a/seed_{seed}": "done" for cell in ("maddpg", "iddpg") for seed in (0, 1)}
    log = (victim.log_folder / "train.log").read_text()
    assert "--resume" in log and "Resuming" in log  # resumed from its checkpoint, not restarted
    # its wall time is the resumed part's, so its rate counts that part's steps only
    resumed_from = int(re.search(r"\(step (\d+)\)", log).group(1))
    assert 0 < resumed_from < 300
    assert json.loads(victim.marker("done").read_text()) | {"seconds": 0} == {
        "seconds": 0, "steps": 300 - resumed_from, "resumed_from": resumed_from
    }
    assert json.loads(victim.marker("failures").read_text())["count"] == 1
    model = MADDPG.load(victim.run_folder / "spread-3a.zip")
    assert model.num_timesteps == 300 and model._n_updates == 250
    # run again: nothing to do
    assert run_local(study, folder, workers=2) == {}
    # a run that another runner started meanwhile (its live process in the marker) is left alone, its folder untouched
    other = tasks(study, folder)[1]
    done_marker = other.marker("done").read_text()
    other.marker("done").unlink()
    other.marker("running").write_text(json.dumps({"host": socket.gethostname(), "pid": os.getpid()}))
    assert run_task(study, other) == "running"
    assert (other.run_folder / "spread-3a.zip").is_file()
    other.marker("running").unlink()
    other.marker("done").write_text(done_marker)
    counts = status(study, folder)["counts"]
    assert counts == {"done": 4, "running": 0, "failed": 0, "missing": 0}

    paths = write_report(study, folder, reps=200)
    assert all(path.is_file() for path in paths.values())
    verdicts = json.loads(paths["verdicts"].read_text())
    assert verdicts["budget"]["n_timesteps"] == 300
    claim = verdicts["claims"][0]
    assert claim["final"]["verdict"] in ("confirmed", "refuted", "inconclusive") and claim["final"]["seeds"] == [2, 2]
    report = paths["report"].read_text()
    assert "300 env steps per run" in report and "| c1: maddpg > iddpg |" in report and "no verdict" not in report
    # each cell's scores: the IQM and mean over its seeds, as the final scores of its runs give them
    row = verdicts["scores"][0]
    finals = [load_curve(task.run_folder).final(300) for task in tasks(study, folder) if task.cell.label == row["label"]]
    assert row["seeds"] == [0, 1] and row["final"]["mean"] == pytest.approx(np.mean(finals))
    assert f"| {row['label']} | spread-3a | 2 | {row['final']['iqm']:.1f} " in report
    assert row["final"]["per_seed"] == pytest.approx(finals)
    assert f"| {row['label']} | spread-3a | 0, 1 | {finals[0]:.1f}, {finals[1]:.1f} | " in report
    raw = json.loads(paths["results"].read_text())["sb3_marl"]["spread-3a"]["maddpg"]["seed_0"]
    assert [raw[f"step_{k}"]["step_count"] for k in range(3)] == [100, 200, 300] and len(raw["step_0"]["return"]) == 2

    # the command line: status and report on the same folder; another budget in it is refused
    assert main(["status", str(study_file), "--folder", str(folder)]) == 0
    assert main(["report", str(study_file), "--folder", str(folder), "--reps", "100"]) == 0
    with pytest.raises(ValueError, match="holds results of .* a study's folder holds one budget"):
        main(["run", str(study_file), "--folder", str(folder), "-n", "400"])
    prepare_folder(study.with_budget(seeds=[0, 1, 2]), folder)  # more seeds of the same budget: the same folder


def test_a_results_folder_names_its_study_and_budget(tmp_path: Path):
    study = load_study("fig11").with_budget([0, 1, 2], 1000, 100, 500, 2)
    prepare_folder(study, tmp_path)
    assert runner.folder_study(tmp_path, [0, 1, 2]) == study
    assert runner.folder_study(tmp_path, [4], ["maddpg/simple-tunnel-6a"]) == study.with_budget([4]).with_cells(
        ["maddpg/simple-tunnel-6a"]
    )


def test_figure_of_a_study_still_running_marks_its_empty_panels(tmp_path: Path):
    study = load_study("fig8").with_cells(["maddpg", "maddpg_l"])
    steps = np.arange(1, 4) * 100
    curves = {("maddpg", "spread-3a"): {seed: Curve(steps, steps + seed, (steps + seed)[:, None]) for seed in (0, 1)}}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an empty panel's legend would warn
        figure(study, curves, tmp_path / "fig8.png")
    assert (tmp_path / "fig8.png").stat().st_size > 0


@pytest.mark.slow
def test_a_marker_left_by_a_dead_host_is_reclaimed(tmp_path, monkeypatch):
    """Another host's ``.running`` marker counts while its heartbeat is fresh; once stale, the run is resumed here."""
    study = parse_study({**TINY_STUDY, "seeds": [0], "cells": TINY_STUDY["cells"][:1], "claims": []})
    (task,) = tasks(study, tmp_path)
    task.log_folder.mkdir(parents=True)
    marker = task.marker("running")
    marker.write_text(json.dumps({"host": "a-node-that-died", "pid": 1}))
    assert task_state(task) == "running" and run_local(study, tmp_path) == {}  # left alone: it may be training
    stale = time.time() - runner.STALE_S - 1
    os.utime(marker, (stale, stale))
    assert task_state(task) == "missing"
    # A run writes its marker every HEARTBEAT_S seconds while it trains, and removes it at the end
    monkeypatch.setattr(runner, "HEARTBEAT_S", 0.05)
    beats: set[float] = set()
    thread = threading.Thread(target=lambda: run_task(study, task))
    thread.start()
    while thread.is_alive():
        with contextlib.suppress(FileNotFoundError):
            beats.add(marker.stat().st_mtime)
        time.sleep(0.01)
    assert task_state(task) == "done" and not marker.exists()
    assert len(beats) >= 3, beats


def test_status_counts_each_runs_progress_and_a_running_runs_own_rate(tmp_path, capsys):
    """A running run is as far as its last evaluation, at its measured rate; an interrupted one at its checkpoint."""
    study_file = tmp_path / "one.yml"
    study_file.write_text(yaml.safe_dump({**TINY_STUDY, "cells": TINY_STUDY["cells"][:1], "claims": []}))
    study = load_study(str(study_file))
    running, interrupted = tasks(study, tmp_path)
    for task in (running, interrupted):
        task.run_folder.mkdir(parents=True)
    np.savez(running.run_folder / "evaluations.npz", timesteps=np.array([100, 200]), results=np.zeros((2, 2)))
    (running.run_folder / "checkpoint_100_steps.ckpt").touch()
    live = {"host": socket.gethostname(), "pid": os.getpid(), "started": time.time() - 100.0, "resumed_from": 0}
    running.marker("running").write_text(json.dumps(live))
    (interrupted.run_folder / "checkpoint_100_steps.ckpt").touch()
    result = status(study, tmp_path, workers=1)
    assert result["runs"] == {"maddpg/spread-3a/seed_0": "running", "maddpg/spread-3a/seed_1": "missing"}
    assert result["progress"] == {"maddpg/spread-3a/seed_0": 200, "maddpg/spread-3a/seed_1": 100}
    # about 2 steps/s (200 steps in 100 s) for both: 100 steps left for one, 200 for the other
    assert result["steps_per_s"]["maddpg/spread-3a"] == pytest.approx(2.0, rel=0.05)
    assert result["remaining_hours"] * 3600 == pytest.approx(100 / 2 + 200 / 2, rel=0.05)
    capsys.readouterr()
    assert main(["status", str(study_file), "--folder", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "running  maddpg/spread-3a/seed_0  (200 of 300 env steps)" in printed
    assert "missing  maddpg/spread-3a/seed_1  (100 of 300 env steps)" in printed

def test_status_gives_a_cell_not_measured_yet_the_rate_of_its_env_and_set(tmp_path):
    """A new cell runs at about the rate of the finished cells with its env and ``conf``, not at the median of all."""
    cells = [{"algo": "maddpg", "env": "spread-3a"},
             {"algo": "maddpg", "env": "spread-3a", "label": "fast", "conf": "reference"},
             {"algo": "iddpg", "env": "spread-3a", "label": "new_fast", "conf": "reference"}]
    study_file = tmp_path / "three.yml"
    study_file.write_text(yaml.safe_dump({**TINY_STUDY, "seeds": [0], "cells": cells, "claims": []}))
    study = load_study(str(study_file))
    slow, fast, _ = tasks(study, tmp_path)
    for task, seconds in ((slow, 300.0), (fast, 3.0)):
        task.log_folder.mkdir(parents=True)
        task.marker("done").write_text(json.dumps({"steps": 300, "seconds": seconds}))
        task.run_folder.mkdir(parents=True)
        np.savez(task.run_folder / "evaluations.npz", timesteps=np.array([300]), results=np.zeros((1, 2)))
    result = status(study, tmp_path, workers=1)
    assert result["runs"]["new_fast/spread-3a/seed_0"] == "missing"
    assert result["steps_per_s"] == {"maddpg/spread-3a": pytest.approx(1.0), "fast/spread-3a": pytest.approx(100.0)}
    assert result["remaining_hours"] * 3600 == pytest.approx(300 / 100.0)  # not 300 / 50.5, the median of both


def _slurm_is_up() -> bool:
    import shutil
    import subprocess

    if shutil.which("scontrol") is None:
        return False
    return "is UP" in subprocess.run(["scontrol", "ping"], capture_output=True, text=True).stdout


@pytest.mark.slow
@pytest.mark.skipif(not _slurm_is_up(), reason="no Slurm cluster here (.ci/run starts one: .ci/start-slurm)")
def test_tiny_study_on_slurm_with_a_requeued_job(tmp_path: Path):
    import subprocess

    pytest.importorskip("submitit")
    from sb3_marl.study.slurm import submit

    study_file = tmp_path / "tiny.yml"
    study_file.write_text(yaml.safe_dump(TINY_STUDY))
    study = load_study(str(study_file))
    folder = tmp_path / "results"
    submitted = submit(study, folder, time_min=10, array_parallelism=2)
    assert len(submitted) == 4
    victim, job = submitted[0]
    deadline = time.time() + 180
    while time.time() < deadline and not list(victim.run_folder.glob("checkpoint_*_steps.ckpt")):
        time.sleep(0.2)
    # Slurm stops the job mid-run and starts it again: the run resumes from its checkpoint
    subprocess.run(["scontrol", "requeue", str(job.job_id)], check=True)
    assert [job.result() for _, job in submitted] == ["done"] * 4
    assert "Resuming" in (victim.log_folder / "train.log").read_text()
    assert status(study, folder)["counts"]["done"] == 4
    requeued = MADDPG.load(victim.run_folder / "spread-3a.zip")
    assert requeued.num_timesteps == 300
    # the same result as the run never interrupted, trained here
    alone = study.with_cells([victim.cell.key]).with_budget(seeds=[victim.seed])
    assert run_local(alone, tmp_path / "uninterrupted") == {f"{victim.cell.key}/seed_{victim.seed}": "done"}
    reference = MADDPG.load(Task(victim.cell, victim.seed, tmp_path / "uninterrupted").run_folder / "spread-3a.zip")
    for param, expected in zip(requeued.policy.parameters(), reference.policy.parameters(), strict=True):
        assert th.equal(param, expected)
    assert main(["run", str(study_file), "--folder", str(folder), "--executor", "slurm"]) == 0  # nothing left
    paths = write_report(study, folder, reps=200)
    assert all(path.is_file() for path in paths.values())


@pytest.mark.slow
def test_a_cell_with_a_hyperparameter_set_trains_from_it(tmp_path):
    """``conf: reference`` runs the cell from the zoo's reference set, under the study's budget and overrides."""
    data = {**TINY_STUDY, "seeds": [0], "cells": [
        {"algo": "maddpg", "env": "spread-3a", "conf": "reference", "label": "maddpg_ref", "params": TINY_PARAMS}
    ], "claims": []}
    study = parse_study(data)
    (task,) = tasks(study, tmp_path)
    assert task.cell.conf == "reference"
    assert run_task(study, task) == "done"
    config = yaml.load((task.run_folder / "spread-3a" / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
    values = dict(config)
    assert (values["max_grad_norm"], values["action_reg_coef"], values["train_freq"]) == (0.5, 1e-3, 100)
    assert (values["batch_size"], values["learning_starts"]) == (32, 50)  # the study's and the cell's overrides


@pytest.mark.slow
def test_cells_read_another_studys_runs_in_place(tmp_path):
    """A cell with ``results`` is never trained: its runs are the other study's, at the same budget, and must be done."""
    source = parse_study({**TINY_STUDY, "seeds": [0]})
    borrowed = [{**cell, "results": "../tiny"} for cell in TINY_STUDY["cells"]]
    reader = parse_study({**TINY_STUDY, "name": "reader", "seeds": [0], "cells": borrowed})
    prepare_folder(source, tmp_path / "tiny")
    with pytest.raises(ValueError, match=r"maddpg/spread-3a reads its runs from .*tiny, where seed 0 is missing"):
        run_local(reader, tmp_path / "reader")
    trained = run_local(source, tmp_path / "tiny", workers=2)
    assert trained == {"maddpg/spread-3a/seed_0": "done", "iddpg/spread-3a/seed_0": "done"}
    with pytest.raises(ValueError, match="must hold runs of this study's budget"):
        run_local(reader.with_budget(n_timesteps=400), tmp_path / "reader-400")
    assert run_local(reader, tmp_path / "reader") == {}  # nothing to train
    assert status(reader, tmp_path / "reader")["counts"]["done"] == 2
    assert not (tmp_path / "reader" / "maddpg").exists()
    paths = write_report(reader, tmp_path / "reader", reps=100)
    assert "c1" in paths["report"].read_text()
