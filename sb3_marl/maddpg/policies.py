"""MADDPG's policy aliases: every agent's actor and critics in one agent-batched policy."""

from sb3_marl.common.policies import MultiAgentPolicy

MlpPolicy = MultiAgentPolicy
