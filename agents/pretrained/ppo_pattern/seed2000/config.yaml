algo: ppo
env_id: HubEV-Random-v0
seed: 2000
timesteps: 600000
config_file: configs/agents/ppo_pattern.yaml
policy: MlpPolicy
n_timesteps: 1000000
n_envs: 8
vec_env: dummy
normalize:
  norm_obs: true
  norm_reward: true
policy_kwargs:
  net_arch:
    pi:
    - 128
    - 128
    vf:
    - 128
    - 128
  activation_fn: tanh
  log_std_init: -1.0
noise_type: null
noise_std: 0.1
eval_freq: 100000
eval_episodes: 10
save_freq: 200000
bc_epochs: 30
bc_batch_size: 256
bc_learning_rate: 0.001
bc_validation_fraction: 0.2
bc_critic_warmup_steps: 5000
n_steps: 512
batch_size: 256
n_epochs: 10
learning_rate: 0.0003
gamma: 0.99
gae_lambda: 0.95
clip_range: 0.2
ent_coef: 0.0
vf_coef: 0.5
max_grad_norm: 0.5
env_kwargs:
  action_mode: pattern
  safety_layer: asr
  reward:
    loss: 1.0
    loss_baseline: even_split
