"""The policy aliases of MATD3 and its special cases: every agent's actors and critics in one agent-batched policy."""

from sb3_marl.common.policies import MultiAgentPolicy
from sb3_marl.common.sequence import SEQUENCE_POLICIES, AttentionPolicy, GruPolicy, LstmPolicy, TransformerPolicy

MlpPolicy = MultiAgentPolicy

#: ``policy=`` by name: the MLP actors and every registered sequence actor
POLICY_ALIASES = {"MlpPolicy": MlpPolicy, **{policy.__name__: policy for policy in SEQUENCE_POLICIES.values()}}

__all__ = ["POLICY_ALIASES", "AttentionPolicy", "GruPolicy", "LstmPolicy", "MlpPolicy", "TransformerPolicy"]
