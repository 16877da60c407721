# FACMAC with the particle-env settings of its authors' code base, github.com/oxwhirl/facmac (commit d7e62b8):
# this project's second set, beside the paper's tables in ../facmac.yml. Select it with `-conf reference`.
#
# What it is for: at the paper's critic learning rate (1e-2) FACMAC's utilities on predator-prey go dead (constant
# across states, zero action gradient), and at 1e-3 Q_tot diverges (docs/benchmarks.md "Stability"); the authors'
# code base trains with gradient clipping, a damped Adam, slow targets, a short horizon and a monotonic mixer.
#
# Each value and the file it comes from (src/config/algs/facmac_pp.yaml unless named):
# - learning_rate 0.01, critic_learning_rate 0.01: `lr`, `critic_lr`
# - gamma 0.85: `gamma`
# - tau 0.001: `target_update_mode: soft`, `target_update_tau`
# - max_grad_norm 0.5: `grad_norm_clip`; src/learners/facmac_learner.py clips the actors' and the critic's (with
#   the mixer's) gradients with clip_grad_norm_. Here each agent's utility and actor on its own, the mixer as one
#   more unit
# - optimizer_kwargs eps 0.01: `optimizer: adam`, `optimizer_epsilon`
# - action_reg_coef 1e-3: src/learners/facmac_learner.py, `pg_loss = -Q.mean() + (pi**2).mean() * 1e-3`. There the
#   penalty is on the actions after tanh; here on the pre-tanh output (the same for small outputs, stronger where
#   the actions saturate)
# - policy_kwargs mixer monotonic, mixing_embed_dim 64, hypernet_dim 64: `mixer: "qmix"`, `mixing_embed_dim`,
#   `hypernet_embed`
# - noise_rate 0.1, epsilon 0: `exploration_mode: "gaussian"`, `act_noise` 0.1 (no epsilon-random actions)
# - batch_size 800, train_freq 25, gradient_steps 1: `batch_size` 32 episodes of src/config/envs/particle.yaml's
#   `episode_limit` 25 steps, one update per episode (`runner: "episode"`, `learn_interval` 1); here 800 steps
#   per update, one update per 25 env steps (the same samples per env step on the paper's 100-step episodes)
# - buffer_size 125,000: `buffer_size` 5000 episodes of 25 steps
# - learning_starts 800: `start_steps` 0 and `buffer_warmup` 0: it learns once the buffer holds one batch
#
# Not carried over: its agents are GRUs reading their one-hot id and last action (`agent: rnn`, `obs_agent_id`,
# `obs_last_action`); this set keeps the paper's MLP actors. `weight_decay` is in the file but no code reads it.
# n_timesteps is the paper's 2,000,000. Only the team-reward scenarios have entries (FACMAC refuses individual
# rewards).

default: &reference
  n_timesteps: !!float 2e6
  policy: MlpPolicy
  learning_rate: !!float 1e-2
  critic_learning_rate: !!float 1e-2
  buffer_size: 125000
  learning_starts: 800
  batch_size: 800
  train_freq: 25
  gradient_steps: 1
  tau: 0.001
  gamma: 0.85
  epsilon: 0.0
  noise_rate: 0.1
  max_grad_norm: 0.5
  action_reg_coef: !!float 1e-3
  policy_kwargs: "dict(mixer='monotonic', mixing_embed_dim=64, hypernet_dim=64, optimizer_kwargs=dict(eps=0.01))"

predator-prey: &scenario
  <<: *reference
  env_kwargs:
    max_cycles: 100

spread-3a: *scenario
spread-6a: *scenario
spread-9a: *scenario
tunnel: *scenario
