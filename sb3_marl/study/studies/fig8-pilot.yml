# This project's pilot, not a figure of the paper: which setting makes MADDPG learn spread-6a, where the paper's
# tables (Tables 4 and 5: batch 32, critic lr 1e-2) collapse (docs/reproduction.md, "Beyond the paper's settings").
# One run per candidate and seed at 100k steps; the paper-setting runs at 100k are those of results/fig8-300000/.
# The setting with the largest margin of its final greedy return over the untrained policy's is then held fixed for
# the study fig8-settings.
name: fig8-pilot
description: "This project's pilot for fig8-settings: MADDPG on spread-6a under three candidate settings."
seeds:
- 0
- 1
budget:
  n_timesteps: 100000
  learning_starts: 15000
evaluation:
  freq: 5000
  episodes: 20
cells:
- {algo: maddpg, env: spread-6a, label: batch256, params: {batch_size: 256}}
- {algo: maddpg, env: spread-6a, label: critic_lr_1e-3, params: {critic_learning_rate: 0.001}}
- {algo: maddpg, env: spread-6a, label: reference, conf: reference}
# the combination, as the singles disagree (none ends clearly above the untrained policy at 100k): the best single
# (critic lr 1e-3) with the reference set's stabilisers, at the paper's batch 32
- {algo: maddpg, env: spread-6a, label: critic_lr_1e-3_stabilised, params: {critic_learning_rate: 0.001, max_grad_norm: 0.5, action_reg_coef: 0.001}}
