# This project's pilot, not a figure of the paper: which setting makes the coverage tasks learn (spread-3a and
# spread-6a), where every setting tried so far ends near or below standing still (docs/reproduction.md, "Beyond the
# paper's settings": the diagnosis). Two seeds, 100k steps, Fig. 8's protocol; scored by the normalised final
# (0: standing still, 1: the scripted controller). The setting with the best mean normalised final over both envs
# and seeds is then held fixed for the study `learn`. Every value not listed is the paper's (Tables 4 and 5: batch
# 128 on spread-3a, 32 on spread-6a, critic lr 1e-2).
#
# The candidates (twelve; the last two added after the first ten had run 24 of their 40 runs, none of which reached
# 0.2 on spread-3a), each a lever against what the diagnosis found:
# - penalty: the actor-output penalty (action_reg_coef 1e-3, openai/maddpg's): the actors sit saturated (82-97% of
#   their entries), where tanh passes 0.3-1% of the critic's gradient, often on opposite entries of MPE's five-way
#   action (left and right at once);
# - matd3: twin critics and target smoothing: the critics overestimate the greedy policy's return by 30% and more;
# - shared: one actor and one critic for the homogeneous agents (BenchMARL's default), N times the data per network;
# - noise_decay: Gaussian exploration decayed linearly to 0 over the budget, no epsilon-random actions;
# - openai_updates: batch 1024, one update every 100 env steps (openai/maddpg's);
# - tau_0.001: slower targets (the paper's authors' own runs);
# - net128: [128, 128] networks;
# - penalty_critic_lr_1e-3: the penalty at fig8-settings' critic lr 1e-3;
# - normalize: MultiAgentVecNormalize (each agent's observation, the state, and the rewards by the running scale of
#   the discounted return at gamma 0.95): the critics fit targets whose scale grows with the agents (one agent's
#   r / (1 - gamma) runs to -38 on spread-3a and -99 on spread-6a) at the paper's critic lr 1e-2;
# - reward_scale: the reward scaling alone (norm_reward only);
# - movement_axes: the actors make MPE's five-way movement action from one signed value per axis
#   (policy_kwargs movement_axes): 38-61% of the saturated agent-steps push both ways on one axis, where the forces
#   cancel and no gradient tells standing from moving;
# - matd3_movement_axes: the same with MATD3, the best of the first candidates at 24 of their runs.
name: learn-pilot
description: "This project's pilot for the study learn: MADDPG and MATD3 on spread-3a and spread-6a under twelve
  candidate settings, scored by the normalised final."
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
- {algo: maddpg, env: spread-3a, label: penalty, params: {action_reg_coef: 0.001}}
- {algo: maddpg, env: spread-6a, label: penalty, params: {action_reg_coef: 0.001}}
- {algo: matd3, env: spread-3a, label: matd3}
- {algo: matd3, env: spread-6a, label: matd3}
- {algo: maddpg, env: spread-3a, label: shared, params: {policy_kwargs: "dict(share_parameters='all')"}}
- {algo: maddpg, env: spread-6a, label: shared, params: {policy_kwargs: "dict(share_parameters='all')"}}
- {algo: maddpg, env: spread-3a, label: noise_decay, params: {epsilon: 0.0, noise_rate: lin_0.1}}
- {algo: maddpg, env: spread-6a, label: noise_decay, params: {epsilon: 0.0, noise_rate: lin_0.1}}
- {algo: maddpg, env: spread-3a, label: openai_updates, params: {batch_size: 1024, train_freq: 100}}
- {algo: maddpg, env: spread-6a, label: openai_updates, params: {batch_size: 1024, train_freq: 100}}
- {algo: maddpg, env: spread-3a, label: tau_0.001, params: {tau: 0.001}}
- {algo: maddpg, env: spread-6a, label: tau_0.001, params: {tau: 0.001}}
- {algo: maddpg, env: spread-3a, label: net128, params: {policy_kwargs: "dict(net_arch=[128, 128])"}}
- {algo: maddpg, env: spread-6a, label: net128, params: {policy_kwargs: "dict(net_arch=[128, 128])"}}
- {algo: maddpg, env: spread-3a, label: penalty_critic_lr_1e-3, params: {action_reg_coef: 0.001, critic_learning_rate: 0.001}}
- {algo: maddpg, env: spread-6a, label: penalty_critic_lr_1e-3, params: {action_reg_coef: 0.001, critic_learning_rate: 0.001}}
- {algo: maddpg, env: spread-3a, label: normalize, params: {normalize: "dict(norm_obs=True, norm_state=True, norm_reward=True)"}}
- {algo: maddpg, env: spread-6a, label: normalize, params: {normalize: "dict(norm_obs=True, norm_state=True, norm_reward=True)"}}
- {algo: maddpg, env: spread-3a, label: reward_scale, params: {normalize: "dict(norm_obs=False, norm_state=False, norm_reward=True)"}}
- {algo: maddpg, env: spread-6a, label: reward_scale, params: {normalize: "dict(norm_obs=False, norm_state=False, norm_reward=True)"}}
- {algo: maddpg, env: spread-3a, label: movement_axes, params: {policy_kwargs: "dict(movement_axes=True)"}}
- {algo: maddpg, env: spread-6a, label: movement_axes, params: {policy_kwargs: "dict(movement_axes=True)"}}
- {algo: matd3, env: spread-3a, label: matd3_movement_axes, params: {policy_kwargs: "dict(movement_axes=True)"}}
- {algo: matd3, env: spread-6a, label: matd3_movement_axes, params: {policy_kwargs: "dict(movement_axes=True)"}}
