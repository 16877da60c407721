"""Passed with ``--gym-packages`` by tests/test_checkpoint.py: SIGKILL the training at env step $SB3_MARL_KILL_AT."""

import os
import signal

from sb3_marl.common.off_policy_algorithm import MultiAgentOffPolicyAlgorithm

KILL_AT = int(os.environ["SB3_MARL_KILL_AT"])
_on_step = MultiAgentOffPolicyAlgorithm._on_step


def _on_step_then_die(self: MultiAgentOffPolicyAlgorithm) -> None:
    _on_step(self)
    if self.num_timesteps >= KILL_AT:
        os.kill(os.getpid(), signal.SIGKILL)


MultiAgentOffPolicyAlgorithm._on_step = _on_step_then_die  # type: ignore[method-assign]
