!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 256
  - - buffer_size
    - 500000
  - - critic_learning_rate
    - 0.01
  - - env_kwargs
    - N: 3
      continuous_actions: true
      max_cycles: 25
  - - epsilon
    - 0.1
  - - gamma
    - 0.95
  - - learning_rate
    - 0.001
  - - learning_starts
    - 15000
  - - n_timesteps
    - 2000000.0
  - - noise_rate
    - 0.1
  - - policy
    - MlpPolicy
  - - tau
    - 0.01
