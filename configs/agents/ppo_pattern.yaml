# Not rl-zoo3's file: laid out like it (one block per env id, `default` for all), but hubev-train's keys
# (vec_env, eval_*, save_freq, noise_*, bc_*, activation_fn by name) make `rl_zoo3.train -conf` refuse it.
# PPO on the learnable allocation problem of issue 12 (README, "Making the allocation learnable"):
# the hybrid `pattern` action (a_0 picks front pair / diagonal / all four / diagonal / rear pair,
# a_1..2 the all-four axle split), the reference's anti-slip after the agent's torques
# (safety_layer: asr) and the counterfactual energy signal (loss relative to the even split of the
# same demand at the same state). Otherwise ppo.yaml's hyper-parameters.
default:
  policy: MlpPolicy
  n_timesteps: 1000000
  n_envs: 8
  vec_env: batched            # the id's HubEVVectorEnv: the same training as dummy, bit for bit, ~1.3x faster
  normalize: {norm_obs: true, norm_reward: true}
  env_kwargs:
    action_mode: pattern
    safety_layer: asr
    reward: {loss: 1.0, loss_baseline: even_split}
  policy_kwargs:
    net_arch: {pi: [128, 128], vf: [128, 128]}
    activation_fn: tanh
    log_std_init: -1.0          # std exp(-1) = 0.37 action units: a_0 explores the neighbouring patterns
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
