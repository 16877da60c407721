# Paper Fig. 6: FACMAC with the staged schedule (local critics alone until step 1,000,000, then the mixer) against FACMAC.
# Claims: the paper's findings (finding: N, numbered as in docs/reproduction.md) and the paper's remarks, as comparisons the report decides.
name: fig6
description: 'Paper Fig. 6: FACMAC with the staged schedule (local critics alone until step 1,000,000, then the mixer) against
  FACMAC.'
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
- algo: facmac
  env: predator-prey
- algo: facmac_staged
  env: predator-prey
claims:
- id: fig6-staged
  finding: 4
  text: 'The staged schedule does not rescue FACMAC: its performance plunges at the switch and ends below FACMAC''s'
  x: facmac_staged
  y: facmac
  env: predator-prey
  direction: <
