import os

from sb3_marl.common.evaluation import evaluate_policy
from sb3_marl.facmac import FACMAC
from sb3_marl.iddpg import IDDPG
from sb3_marl.maddpg import MADDPG
from sb3_marl.maddpg_l import MADDPG_L
from sb3_marl.matd3 import MATD3

with open(os.path.join(os.path.dirname(__file__), "version.txt")) as file_handler:
    __version__ = file_handler.read().strip()

__all__ = ["FACMAC", "IDDPG", "MADDPG", "MADDPG_L", "MATD3", "evaluate_policy"]
