# Paper Fig. 8: spread with 3, 6 and 9 agents (Tables 4 and 5).
# Claims: the paper's findings (finding: N, numbered as in docs/reproduction.md) and the paper's remarks, as comparisons the report decides.
name: fig8
description: 'Paper Fig. 8: spread with 3, 6 and 9 agents (Tables 4 and 5).'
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
  env: spread-3a
- algo: maddpg_l
  env: spread-3a
- algo: maddpg_lstm
  env: spread-3a
- algo: maddpg
  env: spread-6a
- algo: maddpg_l
  env: spread-6a
- algo: maddpg_lstm
  env: spread-6a
- algo: maddpg
  env: spread-9a
- algo: maddpg_l
  env: spread-9a
- algo: maddpg_lstm
  env: spread-9a
claims:
- id: f2-spread-3a
  finding: 2
  text: The LSTM actor beats MADDPG with few agents
  x: maddpg_lstm
  y: maddpg
  env: spread-3a
- id: f2-vanishes
  finding: 2
  text: The LSTM actor's edge over MADDPG vanishes at 6-9 agents
  type: trend
  x: maddpg_lstm
  y: maddpg
  envs: &id001
  - spread-3a
  - spread-6a
  - spread-9a
  direction: <
- id: fig8-spread-3a
  finding: null
  text: 'The paper''s remark: MADDPG-L shows no significant edge over MADDPG with 3 agents (tested as MADDPG-L > MADDPG,
    which the remark expects inconclusive)'
  x: maddpg_l
  y: maddpg
  env: spread-3a
- id: f3-spread-6a
  finding: 3
  text: MADDPG-L beats MADDPG as agents grow
  x: maddpg_l
  y: maddpg
  env: spread-6a
- id: f3-spread-9a
  finding: 3
  text: MADDPG-L beats MADDPG as agents grow
  x: maddpg_l
  y: maddpg
  env: spread-9a
- id: f3-grows
  finding: 3
  text: MADDPG-L's edge over MADDPG grows with the agent count
  type: trend
  x: maddpg_l
  y: maddpg
  envs: *id001
