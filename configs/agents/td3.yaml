# TD3 for HubEV environments (rl-zoo3 layout; keys documented in agents/config.py). Fujimoto et al.
# 2018 defaults with Gaussian exploration noise of 0.1 action units.
default:
  policy: MlpPolicy
  n_timesteps: 300000
  n_envs: 1
  vec_env: dummy
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs:
    action_mode: nullspace
  policy_kwargs:
    net_arch: [256, 256]
  noise_type: normal
  noise_std: 0.1
  learning_rate: 1.0e-3
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  eval_freq: 25000
  eval_episodes: 10
  save_freq: 50000
