# Not rl-zoo3's file: laid out like it (one block per env id, `default` for all), but hubev-train's keys
# (vec_env, eval_*, save_freq, noise_*, bc_*, activation_fn by name) make `rl_zoo3.train -conf` refuse it.
# PPO for HubEV environments (keys documented in agents/config.py). Eight in-process
# envs x 512 steps = 4096 transitions per update (a few episodes of the training distribution);
# rewards normalised (returns are O(1000)), a small initial action std (exp(-2) = 0.14).
default:
  policy: MlpPolicy
  n_timesteps: 2000000
  n_envs: 8
  vec_env: batched            # the id's HubEVVectorEnv: the same training as dummy, bit for bit, ~1.3x faster
  normalize: {norm_obs: true, norm_reward: true}
  env_kwargs:
    action_mode: axle_split     # see sac.yaml
    reward: {loss: 1.0}         # training weight of motor loss power (env default 0.3; README,
                                # learned allocators)
  policy_kwargs:
    net_arch: {pi: [128, 128], vf: [128, 128]}
    activation_fn: tanh
    log_std_init: -2.0          # std exp(-2) = 0.14 action units = 7 % of an axle share
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  eval_freq: 100000
  eval_episodes: 10
  save_freq: 200000
