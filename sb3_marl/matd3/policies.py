"""The policy aliases of MATD3 and its special cases: every agent's actors and critics in one agent-batched policy."""

from sb3_marl.common.actor_kinds import SEQUENCE_POLICIES
from sb3_marl.common.gru import GruPolicy
from sb3_marl.common.policies import MultiAgentPolicy
from sb3_marl.common.sequence_policies import AttentionPolicy, LstmPolicy, TransformerPolicy

MlpPolicy = MultiAgentPolicy

#: ``policy=`` by name: the MLP actors and every registered sequence actor
POLICY_ALIASES = {"MlpPolicy": MlpPolicy, **{policy.__name__: policy for policy in SEQUENCE_POLICIES.values()}}

__all__ = ["POLICY_ALIASES", "AttentionPolicy", "GruPolicy", "LstmPolicy", "MlpPolicy", "TransformerPolicy"]
