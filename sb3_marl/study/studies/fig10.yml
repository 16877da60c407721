# Paper Fig. 10: the tunnel (Table 6). Every algorithm of the paper ran here.
# Claims: the paper's findings (finding: N, numbered as in docs/reproduction.md) and the paper's remarks, as comparisons the report decides.
name: fig10
description: 'Paper Fig. 10: the tunnel (Table 6).'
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
  env: tunnel
- algo: maddpg_l
  env: tunnel
- algo: maddpg_lstm
  env: tunnel
- algo: iddpg
  env: tunnel
- algo: facmac
  env: tunnel
claims:
- id: f2-tunnel
  finding: 2
  text: The LSTM actor beats MADDPG with few agents
  x: maddpg_lstm
  y: maddpg
  env: tunnel
- id: fig10-maddpg_l
  finding: null
  text: "The paper's remark: MADDPG-L performs similarly to MADDPG, with a faster convergence rate (tested as MADDPG-L
    > MADDPG: the curve score measures the faster convergence; the final score the remark expects inconclusive)"
  x: maddpg_l
  y: maddpg
  env: tunnel
