"""The paper's scenarios as native PettingZoo ``ParallelEnv`` s on MPE physics (via ``mpe2``)."""

from sb3_marl.envs.scenarios._base import ArenaParallelEnv, ArenaScenario
from sb3_marl.envs.scenarios.predator_prey import PredatorPreyEnv, PredatorPreyScenario
from sb3_marl.envs.scenarios.simple_tunnel import SimpleTunnelEnv, SimpleTunnelScenario
from sb3_marl.envs.scenarios.spread import SpreadEnv, SpreadScenario
from sb3_marl.envs.scenarios.tunnel import TunnelEnv, TunnelScenario

__all__ = [
    "ArenaParallelEnv",
    "ArenaScenario",
    "PredatorPreyEnv",
    "PredatorPreyScenario",
    "SimpleTunnelEnv",
    "SimpleTunnelScenario",
    "SpreadEnv",
    "SpreadScenario",
    "TunnelEnv",
    "TunnelScenario",
]
