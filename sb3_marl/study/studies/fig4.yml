# Paper Fig. 4: the algorithms on obstacle predator-prey (Table 3's settings).
# Claims: the paper's findings (finding: N, numbered as in docs/reproduction.md) and the paper's remarks, as comparisons the report decides.
name: fig4
description: 'Paper Fig. 4: the algorithms on obstacle predator-prey (Table 3''s settings).'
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
- algo: maddpg
  env: predator-prey
- algo: maddpg_l
  env: predator-prey
- algo: iddpg
  env: predator-prey
- algo: facmac
  env: predator-prey
- algo: maddpg_lstm
  env: predator-prey
claims:
- id: f1-maddpg
  finding: 1
  text: 'CTDE beats IDDPG: MADDPG'
  x: maddpg
  y: iddpg
  env: predator-prey
- id: f1-maddpg_l
  finding: 1
  text: 'CTDE beats IDDPG: MADDPG-L'
  x: maddpg_l
  y: iddpg
  env: predator-prey
- id: f1-maddpg_lstm
  finding: 1
  text: 'CTDE beats IDDPG: MADDPG-LSTMactor'
  x: maddpg_lstm
  y: iddpg
  env: predator-prey
- id: f2-predator-prey
  finding: 2
  text: The LSTM actor beats MADDPG with few agents
  x: maddpg_lstm
  y: maddpg
  env: predator-prey
- id: f4-predator-prey
  finding: 4
  text: FACMAC lags (cold start)
  x: facmac
  y: maddpg
  env: predator-prey
  direction: <
- id: fig4-maddpg_l
  finding: null
  text: 'The paper''s remark: MADDPG-L ends above MADDPG on predator-prey'
  x: maddpg_l
  y: maddpg
  env: predator-prey
