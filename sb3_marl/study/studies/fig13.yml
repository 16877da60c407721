# Paper Fig. 13: LSTM, attention and Transformer actors with seq_len 5, 20 and 50 on predator-prey.
# Claims: the paper's findings (finding: N, numbered as in docs/reproduction.md) and the paper's remarks, as comparisons the report decides.
name: fig13
description: 'Paper Fig. 13: LSTM, attention and Transformer actors with seq_len 5, 20 and 50 on predator-prey.'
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
  label: lstm5
- algo: maddpg_attention
  env: predator-prey
  params:
    seq_len: 5
  label: attention5
- algo: maddpg_transformer
  env: predator-prey
  params:
    seq_len: 5
  label: transformer5
- algo: maddpg_lstm
  env: predator-prey
  params:
    seq_len: 20
  label: lstm20
- algo: maddpg_attention
  env: predator-prey
  params:
    seq_len: 20
  label: attention20
- algo: maddpg_transformer
  env: predator-prey
  params:
    seq_len: 20
  label: transformer20
- algo: maddpg_lstm
  env: predator-prey
  params:
    seq_len: 50
  label: lstm50
- algo: maddpg_attention
  env: predator-prey
  params:
    seq_len: 50
  label: attention50
- algo: maddpg_transformer
  env: predator-prey
  params:
    seq_len: 50
  label: transformer50
claims:
- id: f6-transformer-short
  finding: 6
  text: 'The Transformer is weak when short: better at 20 than at 5'
  x: transformer20
  y: transformer5
  env: predator-prey
- id: f6-transformer-long
  finding: 6
  text: The Transformer is worse at 50 than at 20
  x: transformer50
  y: transformer20
  env: predator-prey
  direction: <
- id: f6-attention-short
  finding: 6
  text: Attention is best when short (above the LSTM at 5)
  x: attention5
  y: lstm5
  env: predator-prey
- id: f6-attention-degrades
  finding: 6
  text: Attention degrades fast with the length (5 above 20)
  x: attention5
  y: attention20
  env: predator-prey
- id: f6-lstm-50
  finding: 6
  text: 'The LSTM is the best trade-off: above attention at 50'
  x: lstm50
  y: attention50
  env: predator-prey
- id: f6-lstm-50-transformer
  finding: 6
  text: 'The LSTM is the best trade-off: above the Transformer at 50'
  x: lstm50
  y: transformer50
  env: predator-prey
