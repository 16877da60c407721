# FACMAC with simulated utilities (paper: Fig. 5): agent a's critic simulates every agent's utility in Q_tot^a.
#
# One entry per paper scenario, from the paper's hyperparameter tables (Table 2, and Tables 3-7 of its appendix).
# Common to all (Table 2): 2,000,000 steps, 100-step episodes, epsilon 0.1, noise rate 0.1, gamma 0.95,
# critic lr 0.01; actor lr 0.001 (Tables 3-7). `default` takes Table 2's batch size 256.
# Per entry: the batch size of the table named in its comment.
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
# FACMAC learns one team value, so only the team-reward scenarios have entries: simple-tunnel-3a/-6a have
# individual rewards, which FACMAC refuses (the paper: "FACMAC is not applicable in this environment").
# The paper runs this variant on predator-prey (Fig. 5, Table 3's settings); the other team-reward scenarios keep
# their tables' batch sizes.

default: &paper
  n_timesteps: !!float 2e6
  policy: MlpPolicy
  learning_rate: !!float 1e-3
  critic_learning_rate: !!float 1e-2
  buffer_size: 500000
  learning_starts: 100000
  batch_size: 256
  tau: 0.01
  gamma: 0.95
  epsilon: 0.1
  noise_rate: 0.1
  utilities: simulated

predator-prey:  # paper Table 3: batch 256
  <<: *paper
  batch_size: 256
  env_kwargs:
    max_cycles: 100

spread-3a:  # paper Table 4: batch 128
  <<: *paper
  batch_size: 128
  env_kwargs:
    max_cycles: 100

spread-6a:  # paper Table 5: batch 32
  <<: *paper
  batch_size: 32
  env_kwargs:
    max_cycles: 100

spread-9a:  # paper Table 5: batch 32
  <<: *paper
  batch_size: 32
  env_kwargs:
    max_cycles: 100

tunnel:  # paper Table 6: batch 128
  <<: *paper
  batch_size: 128
  env_kwargs:
    max_cycles: 100

# mpe2's envs with their own discrete actions (Discrete(n): the actors are Gumbel-softmax ones) and their own
# 25-step episodes, with the common settings above. `--env-kwargs continuous_actions:True` gives Box actions.
# FACMAC learns one team value: spread with its global reward only (local_ratio 0); the others are competitive.
default-discrete: &discrete
  <<: *paper
  env_kwargs:
    continuous_actions: false

simple_spread_v4:
  <<: *discrete
  env_kwargs:
    continuous_actions: false
    local_ratio: 0.0
