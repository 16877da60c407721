from sb3_marl.iddpg.iddpg import IDDPG

__all__ = ["IDDPG"]
