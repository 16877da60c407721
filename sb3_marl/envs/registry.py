"""Scenario names -> environments: :func:`make_env` and :func:`list_envs`.

Every environment is a native PettingZoo ``ParallelEnv`` (:class:`~sb3_marl.envs.scenarios.ArenaParallelEnv`)
with continuous ``Box(0, 1, (5,))`` actions and 100-step episodes by default.  Whether its reward is shared
by the team or individual per agent is ``env.unwrapped.reward_type`` (``"team"`` or ``"individual"``;
``env.reward_type`` works on the unwrapped env too).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from sb3_marl.envs.scenarios import PredatorPreyEnv, SimpleTunnelEnv, SpreadEnv, TunnelEnv
from sb3_marl.envs.scenarios._base import ArenaParallelEnv


class _Entry(NamedTuple):
    factory: Callable[..., ArenaParallelEnv]
    defaults: dict[str, Any]
    description: str


_REGISTRY: dict[str, _Entry] = {
    "predator-prey": _Entry(
        PredatorPreyEnv, {}, "3 predators chase 1 faster, randomly moving prey among 2 obstacles (team reward)"
    ),
    "spread-3a": _Entry(SpreadEnv, {"n_agents": 3}, "3 agents occupy 3 random targets among 2 random obstacles (team reward)"),
    "spread-6a": _Entry(SpreadEnv, {"n_agents": 6}, "6 agents occupy 6 random targets among 3 random obstacles (team reward)"),
    "spread-9a": _Entry(SpreadEnv, {"n_agents": 9}, "9 agents occupy 9 random targets among 5 random obstacles (team reward)"),
    "tunnel": _Entry(
        TunnelEnv, {"n_agents": 3}, "3 agents pass a 0.4 wide gap between two large obstacles to 3 fixed targets (team reward)"
    ),
    "simple-tunnel-3a": _Entry(
        SimpleTunnelEnv, {"n_agents": 3}, "walled tunnel: 3 agents at both ends, each reaching their own target (individual)"
    ),
    "simple-tunnel-6a": _Entry(
        SimpleTunnelEnv, {"n_agents": 6}, "walled tunnel: 6 agents at both ends, each reaching their own target (individual)"
    ),
}


def list_envs() -> dict[str, str]:
    """The known scenario names, each with a one-line description."""
    return {name: entry.description for name, entry in _REGISTRY.items()}


def make_env(name: str, **overrides: Any) -> ArenaParallelEnv:
    """Build the PettingZoo ``ParallelEnv`` of a scenario by name.

    :param name: one of :func:`list_envs` (e.g. ``"spread-6a"``)
    :param overrides: constructor arguments replacing the scenario's defaults (e.g. ``max_cycles=50``,
        ``render_mode="rgb_array"``, ``prey_policy="escape"``); see the env classes in
        :mod:`sb3_marl.envs.scenarios` for the arguments of each.  The number of agents is fixed by the name
    :return: the environment, not yet reset
    """
    if name not in _REGISTRY:
        known = ", ".join(_REGISTRY)
        raise ValueError(f"Unknown environment {name!r}; known environments: {known}")
    entry = _REGISTRY[name]
    fixed = sorted(key for key in overrides if key in entry.defaults and overrides[key] != entry.defaults[key])
    if fixed:
        raise ValueError(
            f"{', '.join(fixed)} of {name!r} is fixed by its name; build {entry.factory.__name__} directly for other values"
        )
    return entry.factory(**{**entry.defaults, **overrides})
