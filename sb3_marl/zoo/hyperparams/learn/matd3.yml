# MATD3 at the paper's settings on this project's 300k-step protocol: the setting of the study `learn`
# (sb3_marl/study/studies/learn.yml, results/learn-300000/; docs/reproduction.md, "Beyond the paper's settings").
# Select it with `-conf learn`.
#
# Where it comes from: the learning pilot (sb3_marl/study/studies/learn-pilot.yml, 12 candidates, spread-3a and
# spread-6a, 2 seeds, 100k steps) chose MATD3 at the paper's settings by the best mean normalised final (-0.04;
# the other candidates -0.13 to -1.14). Reward scaling, observation normalisation, parameter sharing, decayed
# noise, openai/maddpg's larger and rarer updates, tau 0.001, the actor-output penalty, a movement
# parameterisation by axes and [128, 128] networks all scored lower. It is the least bad of those, not a setting
# that reaches the project's targets: docs/reproduction.md gives the study's scores against them.
#
# Each value is the paper's (../matd3.yml: Tables 2-6, batch size per scenario, critic lr 1e-2, gamma 0.95,
# epsilon 0.1, noise rate 0.1, tau 0.01, buffer 500,000), except the two of the protocol the study ran:
# - n_timesteps 300,000 (the paper's 2,000,000 is beyond this project's compute for every figure);
# - learning_starts 15,000 (the paper's entries warm up for 100,000 uniformly random steps, a third of this budget).
# The study evaluates every 5,000 steps over 20 episodes: add --eval-freq 5000 --eval-episodes 20 to do the same.
# simple_spread_v4 is mpe2's spread with 3 agents, its own 25-step episodes and Box actions, as the study ran it.

default: &learn
  n_timesteps: !!float 3e5
  policy: MlpPolicy
  learning_rate: !!float 1e-3
  critic_learning_rate: !!float 1e-2
  buffer_size: 500000
  learning_starts: 15000
  batch_size: 256
  tau: 0.01
  gamma: 0.95
  epsilon: 0.1
  noise_rate: 0.1

predator-prey:  # paper Table 3: batch 256
  <<: *learn
  batch_size: 256
  env_kwargs:
    max_cycles: 100

spread-3a:  # paper Table 4: batch 128
  <<: *learn
  batch_size: 128
  env_kwargs:
    max_cycles: 100

spread-6a:  # paper Table 5: batch 32
  <<: *learn
  batch_size: 32
  env_kwargs:
    max_cycles: 100

spread-9a:  # paper Table 5: batch 32
  <<: *learn
  batch_size: 32
  env_kwargs:
    max_cycles: 100

tunnel:  # paper Table 6: batch 128
  <<: *learn
  batch_size: 128
  env_kwargs:
    max_cycles: 100

simple_spread_v4:  # the paper's common settings (Table 2: batch 256)
  <<: *learn
  env_kwargs:
    N: 3
    max_cycles: 25
    continuous_actions: true
