# This project's study, not a figure of the paper: the setting the pilot chose (learn-pilot.yml; docs/reproduction.md,
# "Beyond the paper's settings": the pilot's table and the choice, recorded before this study ran) on every
# coverage task and the other team tasks, against the paper-setting MADDPG runs already committed, read in place.
#
# The choice: `matd3`, MATD3 at the paper's settings, the best mean normalised final of the pilot's twelve
# candidates (-0.04: +0.11 and +0.19 on spread-3a, -0.22 and -0.23 on spread-6a at 100k steps). The same setting
# for every env (one algorithm for all), each env's values the paper's (Tables 3-6: its batch size, critic lr 1e-2,
# gamma 0.95, epsilon 0.1, noise rate 0.1; zoo/hyperparams/matd3.yml).
#
# The baselines (label maddpg), MADDPG at the paper's settings at this protocol: spread-3a/6a/9a from
# results/fig8-300000/, predator-prey from results/fig4-300000/, tunnel from results/fig10-300000/; mpe2's
# simple_spread_v4 (N=3, 25-step episodes, continuous actions) has no committed runs at this protocol, so its
# paper-setting MADDPG (the zoo's entry with those env_kwargs) is trained here.
#
# Claims: the chosen setting beats the paper's, per env. The targets this project set for it (the final IQM,
# normalised between standing still, 0, and the scripted controller, 1; docs/reproduction.md): spread-3a 0.5,
# spread-6a 0.3, spread-9a 0.15, predator-prey 0.8, tunnel 0.8, simple_spread_v4 0.7, and no cell below 0.
name: learn
description: "This project's study: the learning pilot's chosen setting on the coverage tasks, predator-prey, the
  tunnel and mpe2 spread, against MADDPG at the paper's settings."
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
- {algo: matd3, env: spread-3a}
- {algo: matd3, env: spread-6a}
- {algo: matd3, env: spread-9a}
- {algo: matd3, env: predator-prey}
- {algo: matd3, env: tunnel}
- {algo: matd3, env: simple_spread_v4, params: {env_kwargs: {N: 3, max_cycles: 25, continuous_actions: true}}}
- {algo: maddpg, env: simple_spread_v4, params: {env_kwargs: {N: 3, max_cycles: 25, continuous_actions: true}}}
- {algo: maddpg, env: spread-3a, results: ../fig8-300000}
- {algo: maddpg, env: spread-6a, results: ../fig8-300000}
- {algo: maddpg, env: spread-9a, results: ../fig8-300000}
- {algo: maddpg, env: predator-prey, results: ../fig4-300000}
- {algo: maddpg, env: tunnel, results: ../fig10-300000}
claims:
- id: learn-spread-3a
  finding: null
  text: MATD3, the pilot's choice, beats MADDPG at the paper's settings on spread-3a
  x: matd3
  y: maddpg
  env: spread-3a
- id: learn-spread-6a
  finding: null
  text: MATD3, the pilot's choice, beats MADDPG at the paper's settings on spread-6a
  x: matd3
  y: maddpg
  env: spread-6a
- id: learn-spread-9a
  finding: null
  text: MATD3, the pilot's choice, beats MADDPG at the paper's settings on spread-9a
  x: matd3
  y: maddpg
  env: spread-9a
- id: learn-predator-prey
  finding: null
  text: MATD3, the pilot's choice, beats MADDPG at the paper's settings on predator-prey
  x: matd3
  y: maddpg
  env: predator-prey
- id: learn-tunnel
  finding: null
  text: MATD3, the pilot's choice, beats MADDPG at the paper's settings on tunnel
  x: matd3
  y: maddpg
  env: tunnel
- id: learn-simple_spread_v4
  finding: null
  text: MATD3, the pilot's choice, beats MADDPG at the paper's settings on simple_spread_v4
  x: matd3
  y: maddpg
  env: simple_spread_v4
