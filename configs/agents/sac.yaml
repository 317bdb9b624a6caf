# Not rl-zoo3's file: laid out like it (one block per env id, `default` for all), but hubev-train's keys
# (vec_env, eval_*, save_freq, noise_*, bc_*, activation_fn by name) make `rl_zoo3.train -conf` refuse it.
# SAC for HubEV environments (`default` for every env id, an env id's block overrides
# it key by key; keys documented in agents/config.py). Sized for a 2-core CPU: one in-process env,
# 256x256 networks (SB3's defaults, Haarnoja et al. 2018), one gradient step per two env steps: an
# update costs ~15-25 ms on one core, so at UTD 1 the budget would buy half the data.
default:
  policy: MlpPolicy
  n_timesteps: 300000
  n_envs: 1
  vec_env: dummy
  normalize: {norm_obs: true, norm_reward: false}   # observations are already scaled; this centres them
  env_kwargs:
    action_mode: axle_split     # 2-D: rear-axle shares of F_x and dMz, both always met; the
                                # rear-only vertex (front motors at exactly 0 N m) is reachable
                                # (docs/design.md section 10)
    reward: {loss: 1.0}         # training weight of motor loss power (env default 0.3; README,
                                # learned allocators)
  policy_kwargs:
    net_arch: [256, 256]
  learning_rate: 3.0e-4
  buffer_size: 300000           # ~110 MB of float32 transitions (obs and next obs of 43, 2 actions)
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99                   # 1 s horizon at 10 ms steps: the maneuver's time scale
  train_freq: 2                 # one update per two env steps (update-to-data ratio 0.5)
  gradient_steps: 1
  ent_coef: auto
  eval_freq: 25000
  eval_episodes: 10
  save_freq: 50000
