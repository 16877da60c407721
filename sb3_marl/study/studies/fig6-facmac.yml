# This project's protocol, not the paper's: Fig. 6's question (finding 4: does the staged schedule rescue FACMAC?)
# at Fig. 4's committed protocol (300k steps, learning_starts 15k, evaluation every 5k over 20 episodes, seeds 0-4)
# instead of the paper's 2M steps (fig6.yml), at the paper's settings and at FACMAC's reference set, as
# fig5-facmac.yml does (the FACMAC runs of results/fig4-300000/ and results/fig4-facmac-300000/ read in place).
#
# The mixer's start, scaled: the paper ends the first stage at one million of its 2,000,000 steps ("We set one
# million timesteps to be the end of the first stage"), half the budget; here 150,000 of 300,000, half again, so
# that both stages get the share of the run they get in the paper. Updates before and after it, with learning
# starting at 15,000:
# - the paper's settings (one update per env step): 135,000 with the local critics alone, 150,000 with the mixer;
# - the reference set (one update per 25 env steps): 5,400 before, 6,000 after.
name: fig6-facmac
description: "This project's protocol: Fig. 6 (FACMAC with the staged mixer against FACMAC) on predator-prey at 300k
  steps, the mixer from step 150,000, at the paper's settings and at FACMAC's reference set."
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
- {algo: facmac_staged, env: predator-prey, params: {mixer_start: 150000}}
- {algo: facmac, env: predator-prey, results: ../fig4-300000}
- {algo: facmac, env: predator-prey, label: facmac_staged_reference, conf: reference, params: {mixer_start: 150000}}
- {algo: facmac, env: predator-prey, label: facmac_reference, conf: reference, results: ../fig4-facmac-300000}
claims:
- id: fig6-staged
  finding: 4
  text: 'The staged schedule does not rescue FACMAC: its performance plunges at the switch and ends below FACMAC''s'
  x: facmac_staged
  y: facmac
  env: predator-prey
  direction: <
- id: fig6-staged-reference
  finding: null
  text: The same, with both variants at FACMAC's reference set
  x: facmac_staged_reference
  y: facmac_reference
  env: predator-prey
  direction: <
