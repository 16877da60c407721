"""MATD3's actor step through each agent's first critic alone, against evaluating every critic and keeping the first.

``python benchmarks/matd3_actor_step.py --agents 3 9 --repeats 7 --updates 100``

Both variants run in this one process, interleaved, from copies of one model with a filled buffer: per repeat, the
time of ``updates`` whole updates (``train``, the actor step every ``policy_delay`` = 2 of them) and of ``updates``
actor steps alone (the actor loss, forward and backward). Printed: the medians and the median of the per-repeat
ratios (every critic / first critic alone; above 1: the first alone is faster).
"""

import argparse
import copy
import statistics
import time

import torch as th
from mpe2 import simple_spread_v4

from sb3_marl import MATD3
from sb3_marl.common.type_aliases import MultiAgentReplayBufferSamples


class EveryCriticMATD3(MATD3):
    """The previous actor step: every critic evaluated, the first kept."""

    def _actor_loss(self, data: MultiAgentReplayBufferSamples) -> tuple[th.Tensor, int]:
        policy_actions, penalty = self._policy_actions(data)
        q_policy = self.critic(data.observations, data.states, data.actions, policy_actions=policy_actions)[0]
        return self._with_penalty(-q_policy.mean(dim=1).sum(), penalty), q_policy.shape[0]


def _time(fn, n: int) -> float:
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - start) / n * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", type=int, nargs="+", default=[3, 9])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--updates", type=int, default=100)
    args = parser.parse_args()
    th.set_num_threads(1)
    print(f"torch {th.__version__}, 1 thread")
    print(f"{'N':>3} {'what':<12} {'every ms':>9} {'first ms':>9} {'ratio':>6}")
    for n_agents in args.agents:
        env = simple_spread_v4.parallel_env(N=n_agents, max_cycles=100, continuous_actions=True)
        first = MATD3("MlpPolicy", env, learning_starts=1_000, batch_size=256, seed=0).learn(1_000)
        every = EveryCriticMATD3("MlpPolicy", env, learning_starts=1_000, batch_size=256, seed=0)
        every.policy.load_state_dict(first.policy.state_dict())
        every.replay_buffer = copy.deepcopy(first.replay_buffer)
        every.set_logger(first.logger)
        data = first.replay_buffer.sample(256)

        def actor_step(model: MATD3, data: MultiAgentReplayBufferSamples = data) -> None:
            model.actor.optimizer.zero_grad()
            loss, _ = model._actor_loss(data)
            loss.backward(inputs=list(model.actor.parameters()))

        rows = {"update": ([], []), "actor step": ([], [])}
        for _ in range(args.repeats):
            for i, model in enumerate((every, first)):
                rows["update"][i].append(_time(lambda m=model: m.train(gradient_steps=1, batch_size=256), args.updates))
                rows["actor step"][i].append(_time(lambda m=model: actor_step(m), args.updates))
        for what, (t_every, t_first) in rows.items():
            ratio = statistics.median(e / f for e, f in zip(t_every, t_first, strict=True))
            medians = f"{statistics.median(t_every):>9.3f} {statistics.median(t_first):>9.3f}"
            print(f"{n_agents:>3} {what:<12} {medians} {ratio:>6.3f}")


if __name__ == "__main__":
    main()
