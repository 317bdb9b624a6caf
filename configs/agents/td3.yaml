# Not rl-zoo3's file: laid out like it (one block per env id, `default` for all), but hubev-train's keys
# (vec_env, eval_*, save_freq, noise_*, bc_*, activation_fn by name) make `rl_zoo3.train -conf` refuse it.
# TD3 for HubEV environments (keys documented in agents/config.py). Fujimoto et al.
# 2018 defaults with Gaussian exploration noise of 0.1 action units; one update per two env steps
# (as sac.yaml). The shipped TD3 agent is trained with --action-mode residual: a correction of at
# most residual_range x T_lim on the reference policy (QP + kappa_c + ASR).
default:
  policy: MlpPolicy
  n_timesteps: 300000
  n_envs: 1
  vec_env: dummy
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs:
    action_mode: nullspace
    nullspace_range: 0.2        # see sac.yaml
    residual_range: 0.1         # with --action-mode residual: |dT| <= 0.1 T_lim = 125 N m; a motor the
                                # reference switches off (|T| < 1 N m) stays off only for |a| < 0.008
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
  train_freq: 2
  gradient_steps: 1
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  eval_freq: 25000
  eval_episodes: 10
  save_freq: 50000
