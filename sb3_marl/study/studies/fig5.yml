# Paper Fig. 5: FACMAC with the other agents' utilities from their own critics (facmac) or simulated with the trained agent's critic (facmac_sim).
# Claims: the paper's findings (finding: N, numbered as in docs/reproduction.md) and the paper's remarks, as comparisons the report decides.
name: fig5
description: 'Paper Fig. 5: FACMAC with the other agents'' utilities from their own critics (facmac) or simulated with the
  trained agent''s critic (facmac_sim).'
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
- algo: facmac_sim
  env: predator-prey
claims:
- id: fig5-simulated
  finding: 4
  text: Simulating the other agents' utilities with the trained agent's critic does better than taking them directly
  x: facmac_sim
  y: facmac
  env: predator-prey
