# This project's study, not a figure of the paper: finding 4 (FACMAC lags MADDPG on predator-prey) asked again with
# FACMAC at the settings of its own code base (zoo/hyperparams/reference/facmac.yml, `-conf reference`), beside the
# paper-setting FACMAC and MADDPG runs of results/fig4-300000/, which this study reads in place (Fig. 4's protocol
# at 300k steps: the budget below is that folder's, and `run` checks it).
name: fig4-facmac
description: "This project's settings: FACMAC with its reference set on predator-prey, beside the paper-setting runs
  of fig4 at 300k steps."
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
- {algo: facmac, env: predator-prey, label: facmac_reference, conf: reference}
- {algo: facmac, env: predator-prey, results: ../fig4-300000}
- {algo: maddpg, env: predator-prey, results: ../fig4-300000}
claims:
- id: f4-reference-vs-paper
  finding: null
  text: FACMAC at its reference settings beats FACMAC at the paper's
  x: facmac_reference
  y: facmac
  env: predator-prey
- id: f4-reference
  finding: 4
  text: FACMAC lags MADDPG (cold start), with FACMAC at its reference settings
  x: facmac_reference
  y: maddpg
  env: predator-prey
  direction: <
