"""Training checkpoints: everything a run is, written atomically, so that a resumed run is the run that stopped.

A checkpoint is one zip file:

- ``model.zip``: SB3's own save of the model (parameters, optimizer states, counters, the last observations,
  global states, episode starts and sequence windows, the exploration noise object, the episode statistics);
- ``buffer.npz``: the filled rows of the replay buffer's arrays (its size grows with the stored steps, not with
  the capacity);
- ``state.pkl``, the run's snapshot: the random generators (python, numpy's global one, torch's, the model's own),
  the env copies as they are (their worlds, step counts and generators, a scripted prey's too) with the VecEnv's
  running arrays, and the buffer's write position.

It is written to a temporary file in the same folder, flushed to disk, then renamed over the target: a kill during
the write leaves the previous checkpoint intact and no partial file under the target's name.
"""

import functools
import io
import os
import pickle
import random
import zipfile
from typing import TYPE_CHECKING, Any, TypeVar

import cloudpickle
import numpy as np
import torch as th

from sb3_marl.common.env_util import to_multiagent_vec_env
from sb3_marl.common.vec_env import MultiAgentVecEnv
from sb3_marl.common.vec_normalize import MultiAgentVecNormalize

if TYPE_CHECKING:
    from sb3_marl.common.off_policy_algorithm import MultiAgentOffPolicyAlgorithm

SelfModel = TypeVar("SelfModel", bound="MultiAgentOffPolicyAlgorithm")

#: bumped when the layout of the file changes
FORMAT_VERSION = 2  # 2: the env snapshot keeps the episode monitor's part apart (sb3_marl.common.vec_monitor)


def _rng_snapshot(model: "MultiAgentOffPolicyAlgorithm") -> dict[str, Any]:
    generators = {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": th.get_rng_state(),
        "model": model.np_random.bit_generator.state,
    }
    if th.cuda.is_available():
        generators["cuda"] = th.cuda.get_rng_state_all()
    return generators


def _restore_rng_snapshot(model: "MultiAgentOffPolicyAlgorithm", generators: dict[str, Any]) -> None:
    random.setstate(generators["python"])
    np.random.set_state(generators["numpy"])
    th.set_rng_state(generators["torch"])
    if "cuda" in generators and th.cuda.is_available():
        th.cuda.set_rng_state_all(generators["cuda"])
    model.np_random.bit_generator.state = generators["model"]


def save_checkpoint(model: "MultiAgentOffPolicyAlgorithm", path: str, compress: bool = False) -> str:
    """
    Write a training checkpoint of ``model`` (see the module's docstring) atomically.

    Take it between two iterations of ``learn`` (:class:`~sb3_marl.common.callbacks.TrainingCheckpointCallback`
    does, at the start of a rollout), or outside ``learn``: then everything of the last step, its update included,
    is in it.

    :param model: the model, with its env
    :param path: the checkpoint's file (``.ckpt`` is appended unless it has a suffix)
    :param compress: deflate the buffer's arrays (smaller, slower to write)
    :return: the path written
    """
    if model.env is None:
        raise ValueError("A training checkpoint holds the env's state: the model needs its env (set_env).")
    path = os.fspath(path)
    if not os.path.splitext(path)[1]:
        path += ".ckpt"
    model_bytes = io.BytesIO()
    model.save(model_bytes)
    buffer = model.replay_buffer.filled_snapshot()
    arrays = buffer.pop("arrays")
    arrays_bytes = io.BytesIO()
    (np.savez_compressed if compress else np.savez)(arrays_bytes, **arrays)
    snapshot = {
        "format": FORMAT_VERSION,
        "class": type(model).__name__,
        "num_timesteps": model.num_timesteps,
        "monitor_rows": model.env.monitor_rows,
        "rng": _rng_snapshot(model),
        "env": model.env.snapshot(),
        "buffer": buffer,
    }
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    temporary = os.path.join(folder, f".{os.path.basename(path)}.{os.getpid()}.tmp")
    try:
        with open(temporary, "wb") as file:
            with zipfile.ZipFile(file, "w", zipfile.ZIP_STORED) as archive:
                archive.writestr("state.pkl", cloudpickle.dumps(snapshot))
                archive.writestr("model.zip", model_bytes.getvalue())
                archive.writestr("buffer.npz", arrays_bytes.getvalue())
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.remove(temporary)
    return path


def peek_checkpoint(path: str) -> dict[str, Any]:
    """
    What a checkpoint is of, without loading it.

    :param path: the checkpoint's file
    :return: ``{"class": algorithm name, "num_timesteps": ..., "monitor_rows": episodes in the monitor file}``
    """
    with zipfile.ZipFile(os.fspath(path)) as archive:
        snapshot = pickle.loads(archive.read("state.pkl"))
    return {key: snapshot[key] for key in ("class", "num_timesteps", "monitor_rows")}


def load_checkpoint(cls: type[SelfModel], path: str, env: Any = None, device: th.device | str = "auto") -> SelfModel:
    """
    The model of a training checkpoint, with its env, replay buffer and random generators as they were: calling
    ``learn(total_timesteps - model.num_timesteps, reset_num_timesteps=False)`` then continues the run as if it had
    never stopped (the same updates, the same buffer, bit for bit on the same machine and device).

    :param cls: the algorithm class the checkpoint was written by
    :param path: the checkpoint's file
    :param env: None to continue on the saved env copies; or a VecEnv (any form the algorithms accept) of the same
        agents, spaces and number of copies, whose copies are replaced by the saved ones (its monitor file, if any,
        goes on)
    :param device: the PyTorch device
    :return: the model
    """
    with zipfile.ZipFile(os.fspath(path)) as archive:
        snapshot = pickle.loads(archive.read("state.pkl"))
        if snapshot.get("format") != FORMAT_VERSION:
            raise ValueError(
                f"{path} is not a training checkpoint of this version (format {snapshot.get('format')!r}, this version "
                f"reads {FORMAT_VERSION}): resume it with the version that wrote it."
            )
        if snapshot["class"] != cls.__name__:
            written_by = snapshot["class"]
            raise TypeError(f"{path} is a checkpoint of {written_by}; load it with {written_by}.load_checkpoint.")
        model_bytes = io.BytesIO(archive.read("model.zip"))
        with np.load(io.BytesIO(archive.read("buffer.npz"))) as npz:
            arrays = {name: npz[name] for name in npz.files}
    saved_env = pickle.loads(snapshot["env"])
    venv: MultiAgentVecEnv | MultiAgentVecNormalize
    if env is None:
        # Building the VecEnv resets its copies; restore_snapshot below puts the saved ones in their place.
        venv = MultiAgentVecEnv([functools.partial(cloudpickle.loads, blob) for blob in saved_env["envs"]])
        if "normalizer" in saved_env:  # a normalised env: restore_snapshot below restores the statistics
            venv = MultiAgentVecNormalize(venv, **saved_env["normalizer"]["settings"])
    else:
        venv = to_multiagent_vec_env(env)
    model = cls.load(model_bytes, env=venv, device=device, force_reset=False)
    venv.restore_snapshot(snapshot["env"])
    model.replay_buffer.restore_filled_snapshot({**snapshot["buffer"], "arrays": arrays})
    _restore_rng_snapshot(model, snapshot["rng"])
    return model
