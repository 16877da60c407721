"""
The sequence actors, one module per kind (:mod:`.lstm`, :mod:`.gru`, :mod:`.attention`), on what they share
(:mod:`.base`), and their registry, which the algorithms' policy aliases, FACMAC's policies, the zoo's
``maddpg_<kind>`` names and the error texts read.

A new kind is a module with its extractor and its :class:`~sb3_marl.common.sequence.base.SequencePolicy` subclass
(``kind``, ``bf16_min_seq_len``, its hyperparameters, ``make_extractor``; :mod:`.gru` is one), added to
:data:`SEQUENCE_POLICIES` below, with a FACMAC policy in :mod:`sb3_marl.facmac.policies` and a zoo hyperparameter
file ``maddpg_<kind>.yml``.
"""

from sb3_marl.common.sequence.attention import AttentionPolicy, TransformerPolicy
from sb3_marl.common.sequence.base import SequencePolicy
from sb3_marl.common.sequence.gru import GruPolicy
from sb3_marl.common.sequence.lstm import LstmPolicy

#: every sequence actor's policy, by its ``kind``
SEQUENCE_POLICIES: dict[str, type[SequencePolicy]] = {
    policy.kind: policy for policy in (LstmPolicy, GruPolicy, AttentionPolicy, TransformerPolicy)
}


def sequence_policy_names() -> list[str]:
    """The sequence policies' names, as ``policy=`` takes them (``"LstmPolicy"``, ...)."""
    return [policy.__name__ for policy in SEQUENCE_POLICIES.values()]


__all__ = [
    "SEQUENCE_POLICIES",
    "AttentionPolicy",
    "GruPolicy",
    "LstmPolicy",
    "SequencePolicy",
    "TransformerPolicy",
    "sequence_policy_names",
]
