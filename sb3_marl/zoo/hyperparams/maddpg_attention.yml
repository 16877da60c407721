# MADDPG with the self-attention actor (paper: MADDPG-ATTENTIONactor).
#
# One entry per paper scenario, from the paper's hyperparameter tables (Table 2, and Tables 3-7 of its appendix).
# Common to all (Table 2): 2,000,000 steps, 100-step episodes, epsilon 0.1, noise rate 0.1, gamma 0.95,
# critic lr 0.01 (simple-tunnel-6a: 0.001, Table 7), 4 heads, dropout 0.1 (Table 2's feed-forward width 256 is
# the Transformer's: this actor has no feed-forward layer); actor lr 0.001
# (Tables 3-7). `default` takes Table 2's batch size 256 and seq_len 5.
# Per entry: the batch size and seq_len of the table named in its comment.
# Not in the paper's tables: buffer 500,000 and tau 0.01. The paper names no code base; these two are the
# defaults of the PyTorch MADDPG github.com/starry-sky6688/MADDPG, whose command-line options and defaults the
# paper's Table 2 repeats (max-episode-len 100, time-steps 2,000,000, num-adversaries 1, epsilon 0.1,
# noise-rate 0.1, gamma 0.95, batch-size 256). learning_starts 100,000 (uniformly random steps before the
# first update) is this project's choice: neither the paper nor that code base has such a warm-up (it updates
# as soon as its buffer holds one batch).
# The paper does not say how it evaluates; that code base evaluates every 1,000 steps over 10 episodes: add
# --eval-freq 1000 --eval-episodes 10 to do the same.
# `default` (the common settings, without env_kwargs: an env keeps its own episode length) serves mpe2 ids and
# envs added with sb3_marl.zoo.register_env.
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
  policy_kwargs: "dict(n_heads=4, dropout=0.1)"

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

# mpe2's envs with their own discrete actions (Discrete(n): the actors are Gumbel-softmax ones) and their own
# 25-step episodes, with the common settings above. `--env-kwargs continuous_actions:True` gives Box actions.
default-discrete: &discrete
  <<: *paper
  env_kwargs:
    continuous_actions: false

simple_adversary_v3:
  <<: *discrete

simple_crypto_v3:
  <<: *discrete

simple_push_v3:
  <<: *discrete

simple_reference_v3:
  <<: *discrete

simple_speaker_listener_v4:
  <<: *discrete

simple_spread_v4:
  <<: *discrete

simple_tag_v4:
  <<: *discrete

simple_world_comm_v3:
  <<: *discrete
