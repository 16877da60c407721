import pytest
import torch as th
from mpe2 import simple_spread_v4, simple_tag_v4

from sb3_marl import IDDPG, MADDPG, MADDPG_L

ALGOS = [MADDPG, MADDPG_L, IDDPG]
# Tiny settings: these tests check behaviour, not performance.
TINY = {"learning_starts": 50, "batch_size": 32, "policy_kwargs": {"net_arch": [16, 16]}}


@pytest.fixture(autouse=True)
def _one_thread():
    # Two cores are shared by pytest and torch: one thread each is faster and reproducible.
    th.set_num_threads(1)


def spread(n_agents: int = 3, max_cycles: int = 25):
    return simple_spread_v4.parallel_env(N=n_agents, max_cycles=max_cycles, continuous_actions=True)


def tag(max_cycles: int = 25):
    return simple_tag_v4.parallel_env(max_cycles=max_cycles, continuous_actions=True)
