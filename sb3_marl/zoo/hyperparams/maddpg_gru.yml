# MADDPG with the GRU actor: not in the paper. This project's fourth sequence actor (sb3_marl/common/sequence/gru.py), the
# recurrent cell of FACMAC's and EPyMARL's agents, at the paper's settings of the LSTM actor (maddpg_lstm.yml), so
# that the two compare on the same entries: Table 2, and per entry the batch size and seq_len that Tables 3-7 give
# MADDPG-LSTMactor. Not in the paper's tables either: buffer 500,000 and tau 0.01 (see maddpg_lstm.yml).
# `default` (the common settings, without env_kwargs: an env keeps its own episode length) serves mpe2 ids and
# envs added with sb3_marl.zoo.register_env.

default: &paper
  n_timesteps: !!float 2e6
  policy: GruPolicy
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
