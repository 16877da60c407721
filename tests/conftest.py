import inspect

import pytest
import torch as th
from mpe2 import simple_spread_v4, simple_tag_v4

from sb3_marl import IDDPG, MADDPG, MADDPG_L, MATD3
from sb3_marl.common.sequence import SEQUENCE_POLICIES as KINDS
from sb3_marl.common.sequence import sequence_policy_names

# The per-agent-critic algorithms (FACMAC needs a team reward: tests/test_facmac_matd3.py).
ALGOS = [MADDPG, MADDPG_L, IDDPG, MATD3]
#: every registered sequence actor, and the MLP's: the policies the test matrix runs
SEQUENCE_POLICIES = sequence_policy_names()
POLICIES = ["MlpPolicy", *SEQUENCE_POLICIES]
# Tiny settings: these tests check behaviour, not performance.
TINY = {"learning_starts": 50, "batch_size": 32, "policy_kwargs": {"net_arch": [16, 16]}}
#: the sequence hyperparameters, of which each kind takes its own
SEQUENCE_SETTINGS = ("hidden_size", "n_heads", "ff_dim", "dropout", "n_layers")


def for_policy(policy: str, settings: dict) -> dict:
    """``settings`` with its ``policy_kwargs`` cut to the sequence hyperparameters that ``policy``'s kind takes."""
    taken = inspect.signature({kind.__name__: kind for kind in KINDS.values()}[policy]).parameters
    kwargs = {key: value for key, value in settings["policy_kwargs"].items() if key not in SEQUENCE_SETTINGS or key in taken}
    return {**settings, "policy_kwargs": kwargs}


@pytest.fixture(autouse=True)
def _one_thread():
    # Two cores are shared by pytest and torch: one thread each is faster and reproducible.
    th.set_num_threads(1)


def spread(n_agents: int = 3, max_cycles: int = 25, local_ratio: float = 0.5):
    return simple_spread_v4.parallel_env(N=n_agents, max_cycles=max_cycles, continuous_actions=True, local_ratio=local_ratio)


def team_spread(n_agents: int = 3, max_cycles: int = 25):
    """Spread with the global reward only: every agent gets the team's reward."""
    return spread(n_agents, max_cycles, local_ratio=0.0)


def tag(max_cycles: int = 25):
    return simple_tag_v4.parallel_env(max_cycles=max_cycles, continuous_actions=True)


def discrete_spread(n_agents: int = 3, max_cycles: int = 25, local_ratio: float = 0.5):
    """mpe2's spread with its default discrete actions, ``Discrete(5)``."""
    return simple_spread_v4.parallel_env(N=n_agents, max_cycles=max_cycles, local_ratio=local_ratio)


def discrete_tag(max_cycles: int = 25):
    """mpe2's tag with its default discrete actions (3 adversaries, 1 good agent, ``Discrete(5)``)."""
    return simple_tag_v4.parallel_env(max_cycles=max_cycles)
