# Paper Fig. 11: the simple tunnel with 3 and 6 agents (Tables 6 and 7; individual rewards).
# Claims: the paper's findings (finding: N, numbered as in docs/reproduction.md) and the paper's remarks, as comparisons the report decides.
name: fig11
description: 'Paper Fig. 11: the simple tunnel with 3 and 6 agents (Tables 6 and 7; individual rewards).'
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
  env: simple-tunnel-3a
- algo: maddpg_l
  env: simple-tunnel-3a
- algo: maddpg_lstm
  env: simple-tunnel-3a
- algo: iddpg
  env: simple-tunnel-3a
- algo: maddpg
  env: simple-tunnel-6a
- algo: maddpg_l
  env: simple-tunnel-6a
- algo: maddpg_lstm
  env: simple-tunnel-6a
- algo: iddpg
  env: simple-tunnel-6a
claims:
- id: f2-simple-tunnel-3a
  finding: 2
  text: The LSTM actor beats MADDPG with few agents
  x: maddpg_lstm
  y: maddpg
  env: simple-tunnel-3a
- id: f3-simple-tunnel-6a
  finding: 3
  text: MADDPG-L beats MADDPG as agents grow
  x: maddpg_l
  y: maddpg
  env: simple-tunnel-6a
- id: fig11-maddpg_l-3a
  finding: null
  text: "The paper's remark: MADDPG-L performs similarly to MADDPG, with a faster convergence rate (tested as MADDPG-L
    > MADDPG: the curve score measures the faster convergence; the final score the remark expects inconclusive)"
  x: maddpg_l
  y: maddpg
  env: simple-tunnel-3a
- id: f2-simple-tunnel-6a
  finding: 2
  text: "The LSTM actor's edge over MADDPG vanishes with 6 agents (tested as MADDPG-LSTMactor > MADDPG, which the
    finding expects inconclusive)"
  x: maddpg_lstm
  y: maddpg
  env: simple-tunnel-6a
