from sb3_marl.maddpg.maddpg import MADDPG
from sb3_marl.maddpg.policies import MlpPolicy

__all__ = ["MADDPG", "MlpPolicy"]
