"""Envs: the paper's scenarios by name, mpe2 envs by id, and the multi-agent VecEnv they are trained on."""

import importlib
import os
from collections.abc import Callable
from typing import Any

from pettingzoo import ParallelEnv

from sb3_marl.common.vec_env import AgentLayout, MultiAgentVecEnv, to_multiagent_vec_env
from sb3_marl.envs.registry import list_envs, make_env

__all__ = ["AgentLayout", "MultiAgentVecEnv", "list_envs", "make_env", "make_mpe2_env", "make_vec_env"]


def make_mpe2_env(env_id: str, **env_kwargs: Any) -> ParallelEnv:
    """
    An mpe2 env by id (e.g. ``"simple_spread_v4"``), as a parallel env with continuous actions.

    :param env_id: the mpe2 module name
    :param env_kwargs: arguments of its ``parallel_env`` (``continuous_actions`` defaults to True)
    :return: the parallel env
    """
    try:
        module = importlib.import_module(f"mpe2.{env_id}")
    except ModuleNotFoundError as error:
        raise ValueError(f"Unknown mpe2 env id {env_id!r} (e.g. 'simple_spread_v4').") from error
    env_kwargs.setdefault("continuous_actions", True)
    return module.parallel_env(**env_kwargs)


def _env_factory(env: str | ParallelEnv | Callable[[], ParallelEnv], env_kwargs: dict[str, Any]) -> Any:
    if not isinstance(env, str):
        if env_kwargs:
            raise ValueError("env_kwargs apply to an env given by name; got an env object.")
        return env
    if env in list_envs():
        return lambda: make_env(env, **env_kwargs)
    if env.startswith("simple_"):
        return lambda: make_mpe2_env(env, **env_kwargs)
    raise ValueError(f"Unknown env {env!r}: the scenario names are {list(list_envs())}, or pass an mpe2 env id.")


def make_vec_env(
    env: str | ParallelEnv | Callable[[], ParallelEnv] | Any,
    n_envs: int = 1,
    seed: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    monitor_dir: str | None = None,
) -> MultiAgentVecEnv:
    """
    The multi-agent VecEnv the algorithms train on: one slot per (env copy, agent), in SuperSuit's order.

    :param env: a scenario name (``"spread-3a"``, ...), an mpe2 env id (``"simple_spread_v4"``), a PettingZoo
        ``ParallelEnv``, a factory of one, or a SuperSuit vec env of one
    :param n_envs: number of env copies
    :param seed: seeds the copies ``seed, seed + 1, ...`` at their first reset
    :param env_kwargs: constructor arguments for an env given by name
    :param monitor_dir: if given, finished episodes are written to ``<monitor_dir>/monitor.csv`` in SB3's
        ``Monitor`` format (team return ``r``, length ``l``, time ``t`` and per-agent ``r_<agent>``)
    :return: the VecEnv
    """
    monitor_file = None if monitor_dir is None else os.path.join(monitor_dir, "monitor.csv")
    factory = _env_factory(env, dict(env_kwargs or {}))
    return to_multiagent_vec_env(factory, n_envs=n_envs, seed=seed, monitor_file=monitor_file)
