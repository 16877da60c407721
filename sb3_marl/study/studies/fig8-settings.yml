# This project's settings, not the paper's: Fig. 8's question (finding 3, MADDPG-L against MADDPG as the agents grow)
# asked again at the setting the pilot chose (fig8-pilot.yml; docs/reproduction.md, "Beyond the paper's settings"):
# critic lr 1e-3 instead of Tables 4 and 5's 1e-2, every other value the paper's, the same for every cell. The
# paper-setting study fig8 stays as it is, beside this one.
name: fig8-settings
description: "This project's settings: Fig. 8's MADDPG and MADDPG-L at the pilot's critic lr 1e-3."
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
- {algo: maddpg, env: spread-3a, params: {critic_learning_rate: 0.001}}
- {algo: maddpg_l, env: spread-3a, params: {critic_learning_rate: 0.001}}
- {algo: maddpg, env: spread-6a, params: {critic_learning_rate: 0.001}}
- {algo: maddpg_l, env: spread-6a, params: {critic_learning_rate: 0.001}}
- {algo: maddpg, env: spread-9a, params: {critic_learning_rate: 0.001}}
- {algo: maddpg_l, env: spread-9a, params: {critic_learning_rate: 0.001}}
claims:
- id: fig8-spread-3a
  finding: null
  text: "The paper's remark: MADDPG-L shows no significant edge over MADDPG with 3 agents (tested as MADDPG-L > MADDPG,
    which the remark expects inconclusive)"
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
  envs: [spread-3a, spread-6a, spread-9a]
