# Not rl-zoo3's file: laid out like it (one block per env id, `default` for all), but hubev-train's keys
# (vec_env, eval_*, save_freq, noise_*, bc_*, activation_fn by name) make `rl_zoo3.train -conf` refuse it.
# TD3 warm-started from the exact_loss oracle (issue 12): the `pattern` action, the reference's
# anti-slip after the agent (safety_layer: asr) and the counterfactual energy signal. With
# `--init-from DATASET --timesteps 0` it is the supervised allocator (behaviour cloning only);
# with a budget, BC, a critic warm-up on the dataset with the actor frozen, then TD3 fine-tuning.
# The dataset must be written in the same env (hubev-dataset --action-mode pattern
# --env-kwarg safety_layer=asr --env-kwarg 'reward={"loss": 1.0, "loss_baseline": "even_split"}').
default:
  policy: MlpPolicy
  n_timesteps: 20000
  n_envs: 1
  vec_env: dummy
  normalize: {norm_obs: true, norm_reward: false}
  env_kwargs:
    action_mode: pattern
    safety_layer: asr
    reward: {loss: 1.0, loss_baseline: even_split}
  policy_kwargs:
    net_arch: [256, 256]
  noise_type: normal
  noise_std: 0.05              # half of td3.yaml's: exploration around a cloned expert
  learning_rate: 3.0e-4
  buffer_size: 300000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 2
  gradient_steps: 1
  policy_delay: 2
  target_policy_noise: 0.1
  target_noise_clip: 0.3
  bc_epochs: 30
  bc_critic_warmup_steps: 5000
  eval_freq: 5000
  eval_episodes: 10
  save_freq: 10000
