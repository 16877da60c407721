# This project's protocol, not the paper's: Fig. 5's question (finding 4: do simulated utilities help FACMAC?) at
# Fig. 4's committed protocol (300k steps, learning_starts 15k, evaluation every 5k over 20 episodes, seeds 0-4)
# instead of the paper's 2M steps (fig5.yml), at two settings:
# - the paper's (zoo/hyperparams/facmac_sim.yml, Table 3): facmac_sim trained here, beside the paper-setting FACMAC
#   runs of results/fig4-300000/, read in place. At these settings FACMAC's utilities die (their spread across
#   states is 0.0002 by 40k steps), so this pair may compare two dead variants;
# - FACMAC's reference set (`-conf reference`, zoo/hyperparams/reference/facmac.yml), this project's settings:
#   facmac_sim_reference (the same set with utilities: simulated) trained here, beside fig4-facmac's
#   facmac_reference runs (results/fig4-facmac-300000/), read in place. This pair asks the paper's question of
#   variants that learn.
# The folders read in place hold this budget and protocol (`run` checks them).
name: fig5-facmac
description: "This project's protocol: Fig. 5 (FACMAC with simulated utilities against FACMAC) on predator-prey at
  300k steps, at the paper's settings and at FACMAC's reference set."
seeds:
- 0
- 1
- 2
- 3
- 4
budget:
  n_timesteps: 300000
  learning_starts: 15000
evaluation:
  freq: 5000
  episodes: 20
cells:
- {algo: facmac_sim, env: predator-prey}
- {algo: facmac, env: predator-prey, results: ../fig4-300000}
- {algo: facmac, env: predator-prey, label: facmac_sim_reference, conf: reference, params: {utilities: simulated}}
- {algo: facmac, env: predator-prey, label: facmac_reference, conf: reference, results: ../fig4-facmac-300000}
claims:
- id: fig5-simulated
  finding: 4
  text: Simulating the other agents' utilities with the trained agent's critic does better than taking them directly
  x: facmac_sim
  y: facmac
  env: predator-prey
- id: fig5-simulated-reference
  finding: null
  text: The same, with both variants at FACMAC's reference set
  x: facmac_sim_reference
  y: facmac_reference
  env: predator-prey
