"""Running a study's cells: each (cell, seed) is one ``python -m sb3_marl.train`` run in the study's folder.

Layout: ``<folder>/study.json`` (the budget the results are of), and per cell and seed the zoo log folder
``<folder>/<label>/<env>/seed_<seed>/``, whose run is ``<algo>/<env>_1/`` exactly as ``python -m sb3_marl.train``
writes it (so rl_zoo3's plots read it). Beside the run, the runner keeps ``.running`` (host and pid of the process
training it, when it started and from which step; rewritten every ``HEARTBEAT_S`` seconds while it trains),
``.done`` (the wall time and env steps of the process that finished it: a resumed run's last part, from
``resumed_from``) and ``.failures`` (how many times it failed, the last error). The small results of a run
(``.done``, ``evaluations.npz``, ``monitor.csv``, ``progress.csv``, the config files) are what a repository keeps;
models and checkpoints are not needed once a run is done.

``run`` is idempotent: finished runs are skipped; interrupted ones resume from their latest training checkpoint
(``--resume``); a failed run is retried up to ``max_retries`` times, then reported as failed. A ``.running`` marker
counts as a live run where its process is alive (on this host), or where its heartbeat is younger than ``STALE_S``
(on another host, e.g. a Slurm node): the marker of a job killed or requeued elsewhere goes stale, and the run is
resumed by the next runner that sees it.
"""

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from huggingface_sb3 import EnvironmentName

from sb3_marl.study.spec import Cell, Study, load_study

MAX_RETRIES = 2

#: a run's states (:func:`task_state`): trained to its budget; training in a live process (its marker's heartbeat is
#: fresh); failed more often than the retries allow; not started, or stopped before its budget (to run or resume)
DONE, RUNNING, FAILED, MISSING = "done", "running", "failed", "missing"
RUN_STATES = (DONE, RUNNING, FAILED, MISSING)

#: seconds between two writes of a training run's ``.running`` marker
HEARTBEAT_S = 30.0
#: a marker of another host not written for this long is a dead run's (10 heartbeats: a busy file system's delay)
STALE_S = 10 * HEARTBEAT_S


def source_folder(folder: Path, results: str) -> Path:
    """The folder of another study that a cell reads its runs from (``..`` taken by name: ``folder`` may not exist)."""
    return Path(os.path.normpath(folder / results))


@dataclass(frozen=True)
class Task:
    """One run: a cell at one seed, in the study's folder."""

    cell: Cell
    seed: int
    folder: Path

    @property
    def log_folder(self) -> Path:
        """The zoo's ``-f`` folder of this run (in the other study's folder, for a cell that reads its results)."""
        folder = self.folder if self.cell.results is None else source_folder(self.folder, self.cell.results)
        return folder / self.cell.label / self.cell.env / f"seed_{self.seed}"

    @property
    def env_name(self) -> str:
        """The zoo's name of the env in paths: without a ``module:`` prefix (``mamujoco:HalfCheetah-2x3`` is
        ``HalfCheetah-2x3``)."""
        return str(EnvironmentName(self.cell.env))

    @property
    def run_folder(self) -> Path:
        """Where the zoo writes the run."""
        return self.log_folder / self.cell.algo / f"{self.env_name}_1"

    @property
    def key(self) -> str:
        """The run's name in a study's states and reports: ``<cell key>/seed_<seed>``."""
        return f"{self.cell.key}/seed_{self.seed}"

    def marker(self, name: str) -> Path:
        return self.log_folder / f".{name}"


def tasks(study: Study, folder: Path) -> list[Task]:
    """Every (cell, seed) of the study, cell by cell."""
    return [Task(cell, seed, folder) for cell in study.cells for seed in study.seeds]


def prepare_folder(study: Study, folder: Path) -> None:
    """
    Create the study's folder, or check that the results already in it are of the same budget and protocol; so too
    the folders that cells read their results from.
    """
    folder.mkdir(parents=True, exist_ok=True)
    manifest = folder / "study.json"
    # The seeds are not part of it: more seeds of the same budget add runs to the same folder
    budget = {"name": study.name, **{key: value for key, value in study.budget.items() if key != "seeds"}}
    for source in sorted({cell.results for cell in study.cells if cell.results is not None}):
        theirs = _read(source_folder(folder, source) / "study.json")
        if theirs is None or {**theirs, "name": study.name} != budget:
            raise ValueError(
                f"Cells of {study.name!r} read their runs from {source_folder(folder, source)}, which holds "
                f"{'no study' if theirs is None else theirs}: it must hold runs of this study's budget and protocol "
                f"{ {k: v for k, v in budget.items() if k != 'name'} }."
            )
    if manifest.is_file():
        saved = json.loads(manifest.read_text())
        if saved != budget:
            raise ValueError(
                f"{folder} holds results of {saved}, not of {budget}: a study's folder holds one budget. "
                "Use another --folder for another budget."
            )
    else:
        manifest.write_text(json.dumps(budget, indent=1) + "\n")


def command(study: Study, task: Task, resume: bool) -> list[str]:
    """The ``python -m sb3_marl.train`` command line of a run."""
    cell = task.cell
    params = [f"learning_starts:{study.learning_starts}", *(f"{key}:{value!r}" for key, value in cell.params.items())]
    argv = [sys.executable, "-m", "sb3_marl.train", "--algo", cell.algo, "--env", cell.env, "--seed", str(task.seed)]
    argv += ["-n", str(study.n_timesteps), "-f", str(task.log_folder), "--num-threads", "1"]
    argv += ["--eval-freq", str(study.eval_freq), "--eval-episodes", str(study.eval_episodes)]
    if cell.conf is not None:
        argv += ["-conf", cell.conf]
    if study.checkpoint_freq is not None:
        argv += ["--checkpoint-freq", str(study.checkpoint_freq)]
    if resume:
        argv += ["--resume", str(task.run_folder)]
    return [*argv, "-params", *params]


def folder_study(folder: Path, seeds: list[int] | None = None, cells: list[str] | None = None) -> Study:
    """
    The shipped study whose results ``folder`` holds, at the budget and protocol of its ``study.json``.

    :param folder: a study's results folder
    :param seeds: the seeds (None: the study's)
    :param cells: only these cells, as ``LABEL`` or ``LABEL/ENV`` (None: all)
    :return: the study
    """
    budget = json.loads((folder / "study.json").read_text())
    return load_study(budget.pop("name")).with_budget(seeds, **budget).with_cells(cells)


def pending_tasks(study: Study, folder: Path, max_retries: int = MAX_RETRIES) -> list[Task]:
    """
    The runs left to train (or resume). The runs that a cell reads from another study must be done there.

    :raises ValueError: where a run read from another study is not done
    """
    pending = []
    for task in tasks(study, folder):
        state = task_state(task, max_retries)
        if task.cell.results is not None and state != DONE:
            raise ValueError(
                f"The cell {task.cell.key} reads its runs from {source_folder(folder, task.cell.results)}, where "
                f"seed {task.seed} is {state}: finish that study's run first."
            )
        if state == MISSING:
            pending.append(task)
    return pending


def _read(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def _alive(path: Path) -> bool:
    """Whether the ``.running`` marker at ``path`` is a live run's: its process on this host, its heartbeat elsewhere."""
    marker = _read(path)
    if marker is None:
        return False
    if marker.get("host") != socket.gethostname():
        try:
            return time.time() - path.stat().st_mtime < STALE_S
        except FileNotFoundError:  # its run ended meanwhile
            return False
    try:
        os.kill(int(marker["pid"]), 0)
    except (ProcessLookupError, PermissionError, ValueError):
        return False
    return True


def _wait_with_heartbeat(process: subprocess.Popen, marker: Path, resumed_from: int) -> int:
    """
    Wait for the training process, writing its ``.running`` marker every ``HEARTBEAT_S`` seconds: its host and pid,
    when it started and from which step (so ``status`` measures a running run's rate).
    """
    content = json.dumps(
        {"host": socket.gethostname(), "pid": process.pid, "started": time.time(), "resumed_from": resumed_from}
    )
    while True:
        marker.write_text(content)
        try:
            return process.wait(timeout=HEARTBEAT_S)
        except subprocess.TimeoutExpired:
            continue


def task_state(task: Task, max_retries: int = MAX_RETRIES) -> str:
    """
    ``DONE``, ``RUNNING``, ``FAILED`` (retries used up) or ``MISSING`` (to run, or to resume). A run is done
    by its ``.done`` marker and its ``evaluations.npz`` (the small results a repository keeps, without the models).
    """
    if task.marker("done").is_file() and (task.run_folder / "evaluations.npz").is_file():
        return DONE
    if _alive(task.marker("running")):
        return RUNNING
    failures = _read(task.marker("failures")) or {"count": 0}
    return FAILED if failures["count"] > max_retries else MISSING


def _checkpoint_steps(task: Task) -> int:
    """The env steps of the run's latest training checkpoint, where a resumed run starts (0: none)."""
    if not task.run_folder.is_dir():
        return 0
    names = (re.fullmatch(r"checkpoint_(\d+)_steps\.ckpt", path.name) for path in task.run_folder.iterdir())
    return max((int(name.group(1)) for name in names if name), default=0)


def run_task(study: Study, task: Task, max_retries: int = MAX_RETRIES) -> str:
    """
    Train one run to its budget: resume it from its checkpoint if it has one, retry it on failure. A run that another
    runner has finished or is training meanwhile (a second ``run`` on the same folder, started later) is left alone.

    :return: its final state (``DONE`` or ``FAILED``; ``RUNNING`` where another process trains it)
    """
    state = task_state(task, max_retries)
    if state in (DONE, RUNNING):
        return state
    task.log_folder.mkdir(parents=True, exist_ok=True)
    while True:
        failures = _read(task.marker("failures")) or {"count": 0}
        if failures["count"] > max_retries:
            return FAILED
        resumed_from = _checkpoint_steps(task)
        resume = resumed_from > 0
        if not resume and task.run_folder.exists():
            shutil.rmtree(task.run_folder)  # interrupted before its first checkpoint: start it again
        start = time.time()
        with open(task.log_folder / "train.log", "a") as log:
            log.write(f"\n# {time.strftime('%Y-%m-%d %H:%M:%S')} {' '.join(command(study, task, resume))}\n")
            log.flush()
            process = subprocess.Popen(command(study, task, resume), stdout=log, stderr=subprocess.STDOUT)
            try:
                returncode = _wait_with_heartbeat(process, task.marker("running"), resumed_from)
            finally:  # also when this runner is killed (Slurm's SIGTERM before a requeue): leave no marker
                task.marker("running").unlink(missing_ok=True)
        if returncode == 0 and (task.run_folder / f"{task.env_name}.zip").is_file():
            # the steps this process trained, in its seconds: a resumed run's rate is its last part's
            trained = {"seconds": time.time() - start, "steps": study.n_timesteps - resumed_from}
            task.marker("done").write_text(json.dumps({**trained, "resumed_from": resumed_from}))
            return DONE
        failures = {"count": failures["count"] + 1, "returncode": returncode, "log": str(task.log_folder / "train.log")}
        task.marker("failures").write_text(json.dumps(failures))


def run_local(study: Study, folder: Path, workers: int | None = None, max_retries: int = MAX_RETRIES) -> dict[str, str]:
    """
    Run every missing (or interrupted) run of the study with ``workers`` processes (default: one per core), each
    with one torch thread.

    :return: each run's final state, by ``"<label>/<env>/seed_<seed>"``
    """
    prepare_folder(study, folder)
    pending = pending_tasks(study, folder, max_retries)
    workers = workers or os.cpu_count() or 1
    with ThreadPoolExecutor(max_workers=workers) as pool:
        states = list(pool.map(lambda task: run_task(study, task, max_retries), pending))
    return {task.key: state for task, state in zip(pending, states, strict=True)}


def _median(values: list[float]) -> float:
    """The upper median (an element of ``values``)."""
    return sorted(values)[len(values) // 2]


def _evaluated_steps(task: Task) -> int:
    """The env steps of the run's latest evaluation (0: none yet, or its file is being rewritten)."""
    try:
        with np.load(task.run_folder / "evaluations.npz") as saved:
            return int(saved["timesteps"][-1]) if len(saved["timesteps"]) else 0
    except (OSError, ValueError, KeyError, zipfile.BadZipFile):
        return 0


def status(study: Study, folder: Path, workers: int | None = None, max_retries: int = MAX_RETRIES) -> dict[str, Any]:
    """
    Every run's state and progress, each cell's measured env steps/s, and the time left for ``workers`` processes.

    A run's progress is the env steps it has: its budget when done; the latest of its checkpoint and its last
    evaluation while it trains; its checkpoint otherwise, where a resume starts. A cell's rate is the median of its
    finished runs' (of its running ones' while none has finished: their steps since they started), and a running
    run's time left is at its own rate; a cell without a rate is given that of the cells with its env and ``conf``.

    :return: ``{"runs": {run: state}, "progress": {run: env steps}, "counts": {state: n},
        "steps_per_s": {cell: median}, "remaining_hours": h}``
    """
    runs: dict[str, str] = {}
    progress: dict[str, int] = {}
    rates: dict[str, list[float]] = {}
    live_rates: dict[str, float] = {}
    for task in tasks(study, folder):
        run = task.key
        state = runs[run] = task_state(task, max_retries)
        if state == DONE:
            progress[run] = study.n_timesteps
        elif state == RUNNING:
            progress[run] = max(_checkpoint_steps(task), _evaluated_steps(task))
        else:
            progress[run] = _checkpoint_steps(task)
        done = _read(task.marker("done"))
        if state == DONE and done is not None:
            rates.setdefault(task.cell.key, []).append(done["steps"] / max(done["seconds"], 1e-9))
        live = _read(task.marker("running")) if state == RUNNING else None
        if live is not None and "started" in live and progress[run] > live["resumed_from"]:
            live_rates[run] = (progress[run] - live["resumed_from"]) / max(time.time() - live["started"], 1e-9)
    median_rates = {key: _median(values) for key, values in rates.items()}
    for key in dict.fromkeys(task.cell.key for task in tasks(study, folder)):
        if key in median_rates:
            continue
        # no finished run yet: the running ones' rates
        measured = [rate for run, rate in live_rates.items() if run.startswith(f"{key}/seed_")]
        if measured:
            median_rates[key] = _median(measured)
    overall = _median(list(median_rates.values())) if median_rates else None
    # a cell not measured yet runs at about the rate of the measured ones with its env and hyperparameter set (the
    # network sizes and update schedule that set the cost), or else at the median of all
    cells = {cell.key: cell for cell in study.cells}
    groups: dict[tuple[str, str | None], list[float]] = {}
    for key, cell_rate in median_rates.items():
        groups.setdefault((cells[key].env, cells[key].conf), []).append(cell_rate)
    like = {group: _median(rates) for group, rates in groups.items()}
    left = 0.0
    for task in tasks(study, folder):
        run = task.key
        if runs[run] in (MISSING, RUNNING):
            cell = task.cell
            rate = live_rates.get(run, median_rates.get(cell.key, like.get((cell.env, cell.conf), overall)))
            left += (study.n_timesteps - progress[run]) / rate if rate else float("nan")
    counts = {state: sum(1 for s in runs.values() if s == state) for state in RUN_STATES}
    return {
        "runs": runs,
        "progress": progress,
        "counts": counts,
        "steps_per_s": median_rates,
        "remaining_hours": left / 3600 / (workers or os.cpu_count() or 1),
    }
