algo: td3
env_id: HubEV-Random-v0
seed: 1000
timesteps: 20000
config_file: configs/agents/td3_pattern.yaml
policy: MlpPolicy
n_timesteps: 20000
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
noise_std: 0.05
eval_freq: 5000
eval_episodes: 10
save_freq: 10000
bc_epochs: 30
bc_batch_size: 256
bc_learning_rate: 0.001
bc_validation_fraction: 0.2
bc_critic_warmup_steps: 5000
learning_rate: 0.0003
buffer_size: 300000
learning_starts: 0
batch_size: 256
tau: 0.005
gamma: 0.99
train_freq: 2
gradient_steps: 1
policy_delay: 2
target_policy_noise: 0.1
target_noise_clip: 0.3
env_kwargs:
  action_mode: pattern
  safety_layer: asr
  reward:
    loss: 1.0
    loss_baseline: even_split
init_from: /work/runs/r12/datasets/exact_loss-pattern-asr-cf
