# This project's study, not a figure of the paper: the algorithms on Multi-Agent MuJoCo's HalfCheetah 2x3, the
# field's continuous-control benchmark, at this project's MuJoCo sets (`-conf mujoco`: HARL's tuned MADDPG and
# MATD3 configs, oxwhirl/facmac's FACMAC config; sb3_marl/zoo/hyperparams/mujoco/, each value cited there).
#
# Anchors (docs/guide/mamujoco.md): HARL's published off-policy learning curves for HalfCheetah 2x3
# (PKU-MARL/HARL, assets/mamujoco_off_policy_learning_curve.jpg), read from the figure to about +-200, 10M steps
# with batch 1,000, [256, 256], gamma 0.99 and n-step 10-20: MADDPG about 1,700 at 0.1M steps and 3,800 at 1M;
# MATD3 about 850 and 1,900. Returns are the robot's reward's (the mean over agents), as HARL reports them.
#
# The trade-off (measured on this 2-core machine, one torch thread, another run on the other core): MADDPG and
# MATD3 at HARL's [256, 256] make about 155 and 140 env steps/s while learning (1M steps: 1.8 and 2.0 hours);
# FACMAC at its own [400, 400] with one update per env step about 45 (6.2 hours), at [256, 256] about 70 (4 hours).
# FACMAC runs at [256, 256] here (label facmac_256), everything else of its set kept: 3 seeds of the three cells
# at 1M steps would be about 23 core-hours, against about 30 with its own networks. To stay near the study's 20
# core-hours, facmac_256 runs half the budget (`--cells facmac_256 -n 500000`, results/mamujoco-500000/) and is
# compared with the other two at the steps it reaches (0.1M and 0.5M); MADDPG and MATD3 run the full 1M steps.
name: mamujoco
description: "This project's study: MADDPG, MATD3 and FACMAC on Multi-Agent MuJoCo HalfCheetah 2x3 at the MuJoCo
  sets, against HARL's published curves."
seeds:
- 0
- 1
- 2
budget:
  n_timesteps: 1000000
  learning_starts: 10000
evaluation:
  freq: 10000
  episodes: 10
cells:
- {algo: maddpg, env: "mamujoco:HalfCheetah-2x3", label: maddpg_mujoco, conf: mujoco}
- {algo: matd3, env: "mamujoco:HalfCheetah-2x3", label: matd3_mujoco, conf: mujoco}
- {algo: facmac, env: "mamujoco:HalfCheetah-2x3", label: facmac_256, conf: mujoco, params: {policy_kwargs: "dict(net_arch=[256, 256], mixer='monotonic', mixing_embed_dim=64, hypernet_dim=64, optimizer_kwargs=dict(eps=0.01))"}}
claims:
- id: mamujoco-matd3-vs-maddpg
  finding: null
  text: MATD3 beats MADDPG on HalfCheetah 2x3 at HARL's settings
  x: matd3_mujoco
  y: maddpg_mujoco
  env: "mamujoco:HalfCheetah-2x3"
