# MADDPG with the settings of the original code base, github.com/openai/maddpg (commit 3ceefa0): this project's
# second set, beside the paper's tables in ../maddpg.yml. Select it with `-conf reference`.
#
# What it is for: at the paper's settings MADDPG on spread-6a/9a saturates its actions and drives the agents out
# of the arena (docs/reproduction.md, docs/benchmarks.md "Stability"); openai/maddpg's stabilisers (gradient
# clipping, the actor-output penalty) and its larger, rarer updates are what its authors trained with.
#
# Each value and the file it comes from:
# - learning_rate, critic_learning_rate 1e-2: experiments/train.py `--lr` 1e-2 (one Adam learning rate for both)
# - gamma 0.95: experiments/train.py `--gamma`
# - batch_size 1024: experiments/train.py `--batch-size`
# - net_arch [64, 64]: experiments/train.py `--num-units` 64 in `mlp_model`'s two hidden layers
# - tau 0.01: maddpg/trainer/maddpg.py `make_update_exp`, polyak = 1 - 1e-2
# - buffer_size 1,000,000: maddpg/trainer/maddpg.py `ReplayBuffer(1e6)`
# - train_freq 100, gradient_steps 1: maddpg/trainer/maddpg.py `update`, "only update every 100 steps"
# - learning_starts 25,600: maddpg/trainer/maddpg.py `max_replay_buffer_len = batch_size * max_episode_len`
#   (1024 x its 25-step episodes): no update before the buffer holds that many steps
# - max_grad_norm 0.5: maddpg/trainer/maddpg.py `grad_norm_clipping=0.5` for both networks. There it clips each
#   variable (weight matrix, bias) on its own (maddpg/common/tf_util.py `minimize_and_clip`); here each agent's
#   whole gradient, as PyTorch's clip_grad_norm_ clips a network's: the stricter of the two
# - action_reg_coef 1e-3: maddpg/trainer/maddpg.py `p_train`, `p_reg = mean(square(act_pd.flatparam()))` times
#   1e-3, the actor's pre-activation output
#
# Not from that code base: it has discrete actions only and explores by sampling its policy's Gumbel-softmax; with
# Box actions this set keeps the paper's exploration (epsilon 0.1, noise rate 0.1, Table 2). Its episodes are 25
# steps; the scenarios keep the paper's 100, as the paper's set does. n_timesteps is the paper's 2,000,000.

default: &reference
  n_timesteps: !!float 2e6
  policy: MlpPolicy
  learning_rate: !!float 1e-2
  critic_learning_rate: !!float 1e-2
  buffer_size: 1000000
  learning_starts: 25600
  batch_size: 1024
  train_freq: 100
  gradient_steps: 1
  tau: 0.01
  gamma: 0.95
  epsilon: 0.1
  noise_rate: 0.1
  max_grad_norm: 0.5
  action_reg_coef: !!float 1e-3
  policy_kwargs: "dict(net_arch=[64, 64])"

predator-prey: &scenario
  <<: *reference
  env_kwargs:
    max_cycles: 100

spread-3a: *scenario
spread-6a: *scenario
spread-9a: *scenario
tunnel: *scenario
simple-tunnel-3a: *scenario
simple-tunnel-6a: *scenario
