"""Env construction, as SB3's ``env_util``: env names -> PettingZoo parallel envs, and :func:`make_vec_env`.

The name registry lives here, empty: the packages that provide envs fill it with :func:`register_env`. A package
can also be named with :func:`register_env_module`, to be imported on the first name lookup only, so that the
algorithms (which look names up) never import the envs' modules, and importing them costs nothing until an env is
asked for by name.
"""

import importlib
import os
import warnings
from collections.abc import Callable
from typing import Any, NamedTuple

from pettingzoo import ParallelEnv

from sb3_marl.common.vec_env import MultiAgentVecEnv, to_multiagent_vec_env

#: a factory of a PettingZoo parallel env, called with the env's constructor arguments
EnvFactory = Callable[..., ParallelEnv]


class EnvEntry(NamedTuple):
    """A registered env name: its factory and a one-line description."""

    factory: EnvFactory
    description: str


_REGISTRY: dict[str, EnvEntry] = {}
# Modules that register envs when imported; imported (once) by the first name lookup.
_PENDING_MODULES: list[str] = []


def register_env(name: str, factory: EnvFactory, description: str = "") -> None:
    """
    Make ``name`` usable wherever an env is accepted by name (``make_env``, ``make_vec_env``, the algorithms'
    ``env`` argument, ``python -m sb3_marl.train --env``). Registering a name again replaces its entry.

    :param name: the env's name
    :param factory: called with the env's constructor arguments (``env_kwargs``) to build one copy
    :param description: one line for :func:`list_envs`
    """
    if not isinstance(name, str) or not name:
        raise TypeError(f"An env name is a non-empty string, got {name!r}.")
    if not callable(factory):
        raise TypeError(f"register_env({name!r}, ...) needs a factory returning a PettingZoo ParallelEnv, got {factory!r}.")
    _REGISTRY[name] = EnvEntry(factory, description)


def register_env_module(module: str) -> None:
    """
    Name a module whose import registers envs (with :func:`register_env`); it is imported by the first name lookup.

    :param module: the module's dotted name
    """
    if module not in _PENDING_MODULES:
        _PENDING_MODULES.append(module)


def _registry() -> dict[str, EnvEntry]:
    while _PENDING_MODULES:
        importlib.import_module(_PENDING_MODULES.pop(0))
    return _REGISTRY


def list_envs() -> dict[str, str]:
    """
    :return: every registered env name, with its one-line description
    """
    return {name: entry.description for name, entry in _registry().items()}


def make_env(name: str, **env_kwargs: Any) -> ParallelEnv:
    """
    Build the PettingZoo ``ParallelEnv`` registered as ``name``.

    :param name: a registered name (see :func:`list_envs`), e.g. ``"spread-6a"`` or ``"simple_spread_v4"``
    :param env_kwargs: the env's constructor arguments
    :return: the env, not yet reset
    """
    registry = _registry()
    if name not in registry:
        raise ValueError(f"Unknown env {name!r}; the known names are {list(registry)}. Add others with register_env.")
    return registry[name].factory(**env_kwargs)


def make_vec_env(
    env: str | ParallelEnv | Callable[[], ParallelEnv] | Any,
    n_copies: int = 1,
    seed: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    monitor_dir: str | None = None,
    monitor_keep_rows: int | None = None,
    check_finite: bool = True,
    *,
    n_envs: int | None = None,
) -> MultiAgentVecEnv:
    """
    The multi-agent VecEnv the algorithms train on: one slot per (env copy, agent), in SuperSuit's order.

    :param env: a registered name (a scenario such as ``"spread-3a"``, an mpe2 id such as ``"simple_spread_v4"``),
        a PettingZoo ``ParallelEnv``, a factory of one, or a SuperSuit vec env of one
    :param n_copies: number of env copies (the VecEnv has ``n_copies * n_agents`` slots, its ``num_envs``)
    :param seed: seeds the copies ``seed, seed + 1, ...`` at their first reset; without it each copy draws its own
        seed
    :param env_kwargs: constructor arguments for an env given by name
    :param monitor_dir: if given, finished episodes are written to ``<monitor_dir>/monitor.csv`` in SB3's
        ``Monitor`` format (team return ``r``, length ``l``, time ``t`` and per-agent ``r_<agent>``)
    :param monitor_keep_rows: continue ``monitor.csv`` after its first rows instead of starting it anew (a resumed
        run: the episodes its checkpoint had written)
    :param check_finite: stop with an error naming the copy, agent, step and field at a NaN or infinite
        observation, state, reward or action (1-2.5% of an env step)
    :param n_envs: deprecated, ``n_copies``: SB3's ``make_vec_env`` names its envs so, but here each env copy is
        ``n_agents`` of SB3's envs (the slots), and ``n_envs`` means those everywhere else, as in SB3's buffers
    :return: the VecEnv
    """
    if n_envs is not None:
        warnings.warn(
            "make_vec_env(n_envs=...) is deprecated: the number of env copies is n_copies (SB3's n_envs counts the "
            "VecEnv's slots, one per env copy and agent).",
            DeprecationWarning,
            stacklevel=2,
        )
        n_copies = n_envs
    env_kwargs = dict(env_kwargs or {})
    if isinstance(env, str):
        name = env

        def factory() -> ParallelEnv:
            return make_env(name, **env_kwargs)

        env = factory
    elif env_kwargs:
        raise ValueError("env_kwargs apply to an env given by name; got an env object or factory.")
    monitor_file = None if monitor_dir is None else os.path.join(monitor_dir, "monitor.csv")
    return to_multiagent_vec_env(
        env,
        n_copies=n_copies,
        seed=seed,
        monitor_file=monitor_file,
        monitor_keep_rows=monitor_keep_rows,
        check_finite=check_finite,
    )
