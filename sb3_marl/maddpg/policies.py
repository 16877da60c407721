"""MADDPG's policy aliases: MATD3's (as SB3's DDPG takes TD3's)."""

from sb3_marl.matd3.policies import AttentionPolicy, GruPolicy, LstmPolicy, MlpPolicy, TransformerPolicy

__all__ = ["AttentionPolicy", "GruPolicy", "LstmPolicy", "MlpPolicy", "TransformerPolicy"]
