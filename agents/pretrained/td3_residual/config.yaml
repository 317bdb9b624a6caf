algo: td3
env_id: HubEV-Random-v0
seed: 0
timesteps: 200000
config_file: configs/agents/td3.yaml
policy: MlpPolicy
n_timesteps: 300000
n_envs: 1
vec_env: dummy
normalize:
  norm_obs: true
  norm_reward: false
policy_kwargs:
  net_arch:
  - 256
  - 256
noise_type: normal
noise_std: 0.1
eval_freq: 25000
eval_episodes: 10
save_freq: 50000
learning_rate: 0.001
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
env_kwargs:
  action_mode: residual
  nullspace_range: 0.2
  residual_range: 0.1
  residual_base: reference
