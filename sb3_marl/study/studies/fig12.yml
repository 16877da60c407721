# Paper Fig. 12: LSTM against self-attention actors at seq_len 5 on predator-prey and spread-3a.
# Claims: the paper's findings (finding: N, numbered as in docs/reproduction.md) and the paper's remarks, as comparisons the report decides.
name: fig12
description: 'Paper Fig. 12: LSTM against self-attention actors at seq_len 5 on predator-prey and spread-3a.'
seeds:
- 0
- 1
- 2
budget:
  n_timesteps: 2000000
  learning_starts: 100000
evaluation:
  freq: 1000
  episodes: 10
cells:
- algo: maddpg_lstm
  env: predator-prey
  params:
    seq_len: 5
- algo: maddpg_attention
  env: predator-prey
  params:
    seq_len: 5
- algo: maddpg_lstm
  env: spread-3a
  params:
    seq_len: 5
- algo: maddpg_attention
  env: spread-3a
  params:
    seq_len: 5
claims:
- id: f5-predator-prey
  finding: 5
  text: The attention actor beats the LSTM on predator-prey
  x: maddpg_attention
  y: maddpg_lstm
  env: predator-prey
- id: f5-spread-3a
  finding: 5
  text: The attention actor is weaker than the LSTM on spread
  x: maddpg_attention
  y: maddpg_lstm
  env: spread-3a
  direction: <
