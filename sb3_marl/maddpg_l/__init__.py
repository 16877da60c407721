from sb3_marl.maddpg_l.maddpg_l import MADDPG_L

__all__ = ["MADDPG_L"]
