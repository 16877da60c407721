# MADDPG with the self-attention actor (paper: MADDPG-ATTENTIONactor).
#
# One entry per paper scenario. Common to all (SPEC "Hyperparameters", paper Table 2): 2,000,000 steps,
# 100-step episodes, epsilon 0.1, noise rate 0.1, gamma 0.95, actor lr 0.001, critic lr 0.01, 4 heads,
# feed-forward 256, dropout 0.1.
# Not in the paper's tables, from the code base it builds on: buffer 500,000, tau 0.01, 100,000 initial
# uniformly random steps. Per entry: the batch size and seq_len of the table named in its comment.
# The paper evaluates every 1,000 steps over 10 episodes: add --eval-freq 1000 --eval-episodes 10.
# `default` (the common settings) serves mpe2 ids and envs added with sb3_marl.zoo.register_env.
# Fig. 12 runs it with seq_len 5 on predator-prey and spread-3a: add -params seq_len:5 on predator-prey.

default: &paper
  n_timesteps: !!float 2e6
  policy: AttentionPolicy
  seq_len: 5
  learning_rate: !!float 1e-3
  critic_learning_rate: !!float 1e-2
  buffer_size: 500000
  learning_starts: 100000
  batch_size: 256
  tau: 0.01
  gamma: 0.95
  epsilon: 0.1
  noise_rate: 0.1
  policy_kwargs: "dict(n_heads=4, ff_dim=256, dropout=0.1)"

predator-prey:  # paper Table 3: batch 256, seq_len 3
  <<: *paper
  batch_size: 256
  seq_len: 3
  env_kwargs:
    max_cycles: 100

spread-3a:  # paper Table 4: batch 128, seq_len 5
  <<: *paper
  batch_size: 128
  seq_len: 5
  env_kwargs:
    max_cycles: 100

spread-6a:  # paper Table 5: batch 32, seq_len 3
  <<: *paper
  batch_size: 32
  seq_len: 3
  env_kwargs:
    max_cycles: 100

spread-9a:  # paper Table 5: batch 32, seq_len 3
  <<: *paper
  batch_size: 32
  seq_len: 3
  env_kwargs:
    max_cycles: 100

tunnel:  # paper Table 6: batch 128, seq_len 5
  <<: *paper
  batch_size: 128
  seq_len: 5
  env_kwargs:
    max_cycles: 100

simple-tunnel-3a:  # paper Table 6: batch 128, seq_len 5
  <<: *paper
  batch_size: 128
  seq_len: 5
  env_kwargs:
    max_cycles: 100

simple-tunnel-6a:  # paper Table 7: batch 32, seq_len 3, critic lr 0.001
  <<: *paper
  batch_size: 32
  seq_len: 3
  critic_learning_rate: !!float 0.001
  env_kwargs:
    max_cycles: 100
