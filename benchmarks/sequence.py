"""Sequence actors: memory of the sequence buffer and training throughput of MADDPG with each actor.

- Bytes per stored joint transition of ``SequenceReplayBuffer`` at ``seq_len`` 5, 20, 50 next to the flat
  ``MultiAgentReplayBuffer`` (spread-3a, 3 agents).
- Env steps per second of MADDPG on spread-3a with MlpPolicy and with every sequence actor (LstmPolicy, GruPolicy,
  AttentionPolicy, TransformerPolicy) at ``seq_len`` 5, 20, 50, in the setting of ``benchmarks/throughput.py``
  (one env copy, one update per env step at batch 256, ``net_arch=[64, 64]``, one torch thread), and the update
  time alone. Medians over ``--repeats``; the MLP baseline is measured in the same process.
- The matrix products of one update, counted analytically from the architecture (:func:`update_products`) and
  checked against PyTorch's FLOP counter, and the time ``torch.bmm`` takes for exactly these products, measured in
  the same run: ``update / products`` is how far the update is from its arithmetic.
- With ``--reference``, the sequence actors are also timed on their reference paths: the attention actors' last
  block computing every position's output (before it computed the last position's only, with its projections
  folded), the LSTM backpropagating through autograd step by step (before its hand-written backward); with
  ``--precision fp32 bf16 bf16-all`` each setting of ``precision`` (``bf16-all``: every network in bfloat16). The
  variants alternate within each repeat, on one model; ``vs first`` is each one's update time over the first
  variant's, the median of the per-repeat ratios.
- ``--envs spread-3a predator-prey``: each setting on each env; ``--no-learn``: the update time only.

Usage: ``python benchmarks/sequence.py [--repeats 3] [--steps 300] [--seq-lens 5 20 50] [--reference]
[--precision fp32 bf16 bf16-all] [--envs spread-3a predator-prey] [--no-learn]``
"""

import argparse
import itertools
import os
import statistics
import time

import torch as th
from throughput import BATCH, PRECISIONS, build, record, time_learn, time_update
from torch.utils.flop_counter import FlopCounterMode

from sb3_marl import MADDPG
from sb3_marl.common.buffers import MultiAgentReplayBuffer, SequenceReplayBuffer
from sb3_marl.common.sequence import sequence_policy_names
from sb3_marl.common.sequence.attention import AgentAttentionExtractor
from sb3_marl.common.sequence.lstm import AgentLSTM
from sb3_marl.envs import make_vec_env


def buffer_bytes(seq_lens: list[int], size: int = 10_000) -> dict[str, float]:
    env = make_vec_env("spread-3a")
    spaces = (env.observation_space, env.action_space)
    rows = {"flat": MultiAgentReplayBuffer(size, *spaces, layout=env.layout).nbytes / size}
    for seq_len in seq_lens:
        rows[f"seq_len={seq_len}"] = SequenceReplayBuffer(size, *spaces, layout=env.layout, seq_len=seq_len).nbytes / size
    return rows


#: a batch of products: (batches, m, k, n, how many times per update), each m x k by k x n
Product = tuple[int, int, int, int, int]


def _passes(shapes: list[tuple[int, int, int, int]], forward: int, grad_input: int, grad_weight: int) -> list[Product]:
    """
    The products of layers run ``forward`` times, with the gradient of their input ``grad_input`` times and of their
    weight ``grad_weight`` times: both backward products have the forward product's size (m x n by n x k for the
    input, k x m by m x n for the weight), so each counts as one more of the same shape.
    """
    return [(g, m, k, n, forward + grad_input + grad_weight) for g, m, k, n in shapes]


def _mlp(groups: int, batch: int, sizes: list[int]) -> list[tuple[int, int, int, int]]:
    return [(groups, batch, i, o) for i, o in itertools.pairwise(sizes)]


def update_products(model) -> list[Product]:
    """
    The matrix products of one MADDPG update (``train(1)``, no parameter sharing), from the architecture: the target
    actor on the next inputs and the target critic (forward only); the critic's forward and backward for its loss
    (no input gradient into its first layer, which reads data); the actor's forward and backward with the critic
    judging its actions (the critic's input gradients only, ``backward(inputs=actor)``).

    :param model: a MADDPG model with ``share_parameters="none"``
    :return: the products
    """
    policy, layout = model.policy, model.policy.layout
    n, b, o, a, s = layout.n_agents, model.batch_size, layout.max_obs_dim, layout.act_width, layout.state_dim
    critic_arch = [model.critic.input_layer.out_features] + [layer.out_features for layer in model.critic.body.layers]
    first, rest = [(1, b, s + n * a, n * critic_arch[0])], _mlp(n, b, critic_arch)
    correction = [(n, b, a, critic_arch[0])]  # the actor step's own-action term, W_a (pi_a - u_a)
    products = _passes(first, 2, 0, 0) + _passes(rest, 2, 0, 0)  # target critic; the actor step's critic forward
    products += _passes(first, 1, 0, 1) + _passes(rest, 1, 1, 1)  # the critic's loss
    products += _passes(rest + correction, 0, 1, 0) + _passes(correction, 1, 0, 0)  # the actor step through the critic
    actor = model.actor
    head_in = actor.extractor.features_dim if hasattr(actor, "extractor") else o
    head = _mlp(n, b, [head_in] + [layer.out_features for layer in actor.head.layers] if hasattr(actor, "head") else [])
    if not hasattr(actor, "extractor"):
        sizes = [o] + [layer.out_features for layer in actor.mlp.layers]
        layers = _mlp(n, b, sizes)
        # target forward; online forward, weight gradients, input gradients but into the first layer
        return products + _passes(layers, 2, 0, 1) + _passes(layers[1:], 0, 1, 0)
    extractor, seq_len = actor.extractor, policy.seq_len
    d = extractor.features_dim
    if policy.kind == "gru":
        # each step's input and hidden halves (the hidden one also at the first step, on a zero state, for its bias);
        # autograd step by step, with no input gradient into the window or into the first, zero, state
        inputs, steps = [(n, b, o, 3 * d)] * seq_len, [(n, b, d, 3 * d)] * seq_len
        products += _passes(inputs + steps, 1, 0, 0)  # the target actor
        products += _passes(inputs + steps, 1, 0, 1) + _passes(steps[1:], 0, 1, 0)
        return products + _passes(head, 2, 1, 1)
    if policy.kind == "lstm":
        # each step's input half of the gates and, from the second step, its hidden half (the first hidden state is
        # zero): the target actor forward only; the online actor forward and backward
        inputs, step = [(n, b, o, 4 * d)] * seq_len, [(n, b, d, 4 * d)] * (seq_len - 1)
        products += _passes(inputs + step, 1, 0, 0)
        if extractor.hand_backward:
            # the weights' gradients are one product over all steps each (the window needs no gradient)
            weights = [(n, o, seq_len * b, 4 * d, 1)] + [(n, d, (seq_len - 1) * b, 4 * d, 1)] * (seq_len > 1)
            products += _passes(inputs, 1, 0, 0) + _passes(step, 1, 1, 0) + weights
        else:  # autograd step by step
            products += _passes(inputs, 1, 0, 1) + _passes(step, 1, 1, 1)
        return products + _passes(head, 2, 1, 1)
    blocks = extractor.blocks
    heads = blocks[0].n_heads
    dh = d // heads
    folded_embedding = extractor.last_query_only and len(blocks) == 1
    if not folded_embedding:
        products += _passes([(n, b * seq_len, o, d)], 2, 0, 1)  # the embedding of every position
    for i, block in enumerate(blocks):
        last = i == len(blocks) - 1 and extractor.last_query_only
        rows = b if last else b * seq_len
        ff = _mlp(n, rows, [d, block.ff[0].out_features, d]) if block.ff is not None else []
        if not last:  # every position
            layers = [(n, rows, d, d)] * 4  # queries, keys, values, output projection
            layers += [(n * b * heads, seq_len, dh, seq_len), (n * b * heads, seq_len, seq_len, dh)]  # scores, mixing
            products += _passes(layers + ff, 2, 1, 1)
            continue
        # the last position, the key and value projections folded (AgentAttentionBlock.forward_last)
        layers = [(n, b, d, d)] * 2 + [(n * heads, b, dh, d), (n * heads, b, d, dh)] + ff  # q, out; W_k^T q, W_v
        if not folded_embedding:  # the window is the previous block's output: both operands have gradients
            products += _passes(layers + [(n * b, heads, d, seq_len), (n * b, heads, seq_len, d)], 2, 1, 1)
            continue
        # W_e^T (W_k^T q); W_e (sum_l p_l u_l); sum_l p_l (b_e + pos_l)
        layers += [(n, b * heads, d, o), (n, b * heads, o, d), (n, b * heads, seq_len, d)]
        # the window is data and the position codes a constant: one backward product each for their products
        constant = [(n * b, heads, o, seq_len), (n * b, heads, seq_len, o), (1, n * b * heads, d, seq_len)]
        products += _passes([(n, b, o, d)], 2, 0, 1) + _passes(layers, 2, 1, 1) + _passes(constant, 2, 1, 0)
    return products + _passes(head, 2, 1, 1)


def product_flops(products: list[Product]) -> float:
    return sum(2 * g * m * k * n * times for g, m, k, n, times in products)


def counted_flops(model) -> float:
    """
    The FLOPs of the products of one ``train(1)``, as PyTorch's FLOP counter records them (the cross-check). It does
    not count the CPU's fused attention kernel, which the target actor runs (dropout off) in the blocks that compute
    every position: 2 products per such block fewer than :func:`update_products`. Nor does it count in-place
    products (``baddbmm_``), with which the LSTM adds each step's hidden half of the gates: ``seq_len - 1`` forward
    products per LSTM forward fewer (the target's and the online actor's; the backward's are counted).
    """
    counter = FlopCounterMode(display=False)
    with counter:
        model.train(gradient_steps=1, batch_size=BATCH)
    return counter.get_total_flops()


def product_ms(products: list[Product], repeats: int = 5) -> float:
    """Milliseconds that ``torch.bmm`` takes for these products (each distinct shape timed, medians of ``repeats``)."""
    total = 0.0
    for g, m, k, n, times in products:
        x, w = th.randn(g, m, k), th.randn(g, k, n)
        th.bmm(x, w)
        runs = []
        for _ in range(repeats):
            start = time.perf_counter()
            th.bmm(x, w)
            runs.append(time.perf_counter() - start)
        total += statistics.median(runs) * times * 1e3
    return total


def use(model, path: str, precision: str) -> None:
    """
    Set the model's variant: ``path`` ``"fast"`` or ``"reference"`` (sequence actors), and its ``precision`` (a key
    of ``PRECISIONS``).
    """
    model.precision = PRECISIONS[precision]
    model.bf16_networks = model._resolve_precision()  # what the model decides at creation, read at every update
    for actor in (model.actor, model.actor_target):
        extractor = getattr(actor, "extractor", None)
        if isinstance(extractor, AgentLSTM):
            extractor.hand_backward = path == "fast"
        elif isinstance(extractor, AgentAttentionExtractor):
            extractor.last_query_only = path == "fast"
        # the MLP's and the GRU's have one path only


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--updates", type=int, default=50)
    parser.add_argument("--seq-lens", type=int, nargs="+", default=[5, 20, 50])
    parser.add_argument("--out", default="benchmarks/results/sequence.jsonl")
    parser.add_argument(
        "--reference", action="store_true", help="also time the sequence actors' reference paths"
    )
    parser.add_argument("--precision", nargs="+", default=["fp32"], choices=list(PRECISIONS), help="precision settings")
    parser.add_argument("--envs", nargs="+", default=["spread-3a"], help="the envs (the registry's names)")
    parser.add_argument("--no-learn", action="store_true", help="time the update only (no steps/s)")
    args = parser.parse_args()
    th.set_num_threads(1)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)

    print("bytes per stored joint transition (spread-3a):")
    for name, value in buffer_bytes(args.seq_lens).items():
        print(f"  {name:12s} {value:8.1f}")

    configs = [("MlpPolicy", None)] + [
        (policy, seq_len) for seq_len in args.seq_lens for policy in sequence_policy_names()
    ]
    print(
        f"{'env':13s} {'policy':18s} {'seq_len':>7s} {'path':9s} {'prec':8s} {'bf16 nets':14s} {'steps/s':>8s} "
        f"{'update ms':>9s} {'vs first':>8s} {'GFLOP':>6s} {'counted':>7s} {'bmm ms':>7s} {'GFLOP/s':>7s} {'update/bmm':>10s}"
    )
    for env_name, (policy, seq_len) in itertools.product(args.envs, configs):
        paths = ["fast"] + (["reference"] if args.reference and seq_len else [])
        variants = [(path, precision) for path in paths for precision in args.precision]
        runs = {variant: {"steps_per_s": [], "update_ms": []} for variant in variants}
        kwargs = {"seq_len": seq_len} if seq_len else {}
        env = make_vec_env(env_name, seed=0)
        model = build(MADDPG, env.n_agents, BATCH + 50, policy=policy, env=env, **kwargs)

        for _ in range(args.repeats):
            for variant in variants:
                use(model, *variant)
                if not args.no_learn:
                    runs[variant]["steps_per_s"].append(time_learn(model, args.steps))
                runs[variant]["update_ms"].append(time_update(model, args.updates))
        first = runs[variants[0]]["update_ms"]
        for path, precision in variants:
            use(model, path, precision)
            products = update_products(model)
            flops, counted, bmm_ms = product_flops(products), counted_flops(model), product_ms(products)
            run = runs[(path, precision)]
            update_ms = statistics.median(run["update_ms"])
            row = {
                "env": env_name,
                "policy": policy,
                "seq_len": seq_len,
                "path": path,
                "precision": precision,
                "bf16_networks": sorted(model.bf16_networks),
                "steps_per_s": statistics.median(run["steps_per_s"]) if run["steps_per_s"] else None,
                "update_ms": update_ms,
                "vs_first": statistics.median(t / f for t, f in zip(run["update_ms"], first, strict=True)),
                "product_gflop": flops / 1e9,
                "counted_gflop": counted / 1e9,
                "product_bmm_ms": bmm_ms,
                "bmm_gflop_per_s": flops / bmm_ms / 1e6,
                "update_over_products": update_ms / bmm_ms,
                "runs": run,
                "time": time.strftime("%Y-%m-%d %H:%M:%S"),
            }
            record(
                args.out,
                row,
                f"{env_name:13s} {policy:18s} {seq_len or '-':>7} {path:9s} {precision:8s} "
                f"{','.join(row['bf16_networks']) or '-':14s} {row['steps_per_s'] or float('nan'):8.1f} {update_ms:9.2f} "
                f"{row['vs_first']:8.2f} {flops / 1e9:6.2f} {counted / 1e9:7.2f} {bmm_ms:7.2f} {row['bmm_gflop_per_s']:7.1f} "
                f"{row['update_over_products']:10.2f}",
            )


if __name__ == "__main__":
    main()
