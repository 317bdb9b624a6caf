# hubev-tune --algo td3: the search space (agents/tune.py documents the keys). rl-zoo3's
# sample_td3_params (rl_zoo3/hyperparams_opt.py) on top of configs/agents/td3.yaml, narrowed as
# tune/sac.yaml is (batches, buffers, learning rate); exploration noise of std 0.01..1 action units
# (rl-zoo3 0..1: a std of 0 is no noise, which noise_type null already covers).
gamma: {type: categorical, choices: [0.9, 0.95, 0.98, 0.99, 0.995, 0.999, 0.9999]}
learning_rate: {type: float, low: 1.0e-5, high: 1.0e-2, log: true}
batch_size: {type: categorical, choices: [32, 64, 100, 128, 256, 512]}
buffer_size: {type: categorical, choices: [10000, 100000, 300000]}
tau: {type: categorical, choices: [0.001, 0.005, 0.01, 0.02, 0.05, 0.08]}
train_freq: {type: categorical, choices: [1, 2, 4, 8, 16, 32, 64]}
gradient_steps: {same_as: train_freq}
noise_type: {type: categorical, choices: [ornstein-uhlenbeck, normal, null]}
noise_std: {type: float, low: 0.01, high: 1.0}
policy_kwargs.net_arch:
  type: categorical
  choices: {small: [64, 64], medium: [256, 256], big: [400, 300]}
