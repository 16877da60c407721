"""The policy aliases of MATD3 and its special cases: every agent's actors and critics in one agent-batched policy."""

from sb3_marl.common.policies import MultiAgentPolicy
from sb3_marl.common.sequence_policies import AttentionPolicy, LstmPolicy, TransformerPolicy

MlpPolicy = MultiAgentPolicy

__all__ = ["AttentionPolicy", "LstmPolicy", "MlpPolicy", "TransformerPolicy"]
