"""
The sequence actor kinds, in one registry that the algorithms' policy aliases, FACMAC's policies, the zoo's
``maddpg_<kind>`` names and the error texts read.

A new kind is a module with its extractor and its :class:`~sb3_marl.common.sequence_policies.SequencePolicy`
subclass (``kind``, ``bf16_min_seq_len``, ``make_extractor``; :mod:`sb3_marl.common.gru` is one),
added to :data:`SEQUENCE_POLICIES` below, with a zoo hyperparameter file ``maddpg_<kind>.yml``.
"""

from sb3_marl.common.gru import GruPolicy
from sb3_marl.common.sequence_policies import AttentionPolicy, LstmPolicy, SequencePolicy, TransformerPolicy

#: every sequence actor's policy, by its ``kind``
SEQUENCE_POLICIES: dict[str, type[SequencePolicy]] = {
    policy.kind: policy for policy in (LstmPolicy, GruPolicy, AttentionPolicy, TransformerPolicy)
}


def sequence_policy_names() -> list[str]:
    """The sequence policies' names, as ``policy=`` takes them (``"LstmPolicy"``, ...)."""
    return [policy.__name__ for policy in SEQUENCE_POLICIES.values()]
