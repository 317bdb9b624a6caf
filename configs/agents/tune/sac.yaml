# hubev-tune --algo sac: the search space (agents/tune.py documents the keys). rl-zoo3's
# sample_sac_params (rl_zoo3/hyperparams_opt.py) on top of configs/agents/sac.yaml, narrowed for a
# 2-core CPU: batches up to 512 (rl-zoo3 2048) and buffers up to 3e5 transitions (rl-zoo3 1e6,
# ~370 MB here); the learning rate up to 1e-2 (rl-zoo3 1). gradient_steps = train_freq (update-to-
# data ratio 1), as rl-zoo3 ties them. Not rl-zoo3's log_std_init: it acts only with gSDE, which
# sac.yaml does not use.
gamma: {type: categorical, choices: [0.9, 0.95, 0.98, 0.99, 0.995, 0.999, 0.9999]}
learning_rate: {type: float, low: 1.0e-5, high: 1.0e-2, log: true}
batch_size: {type: categorical, choices: [32, 64, 128, 256, 512]}
buffer_size: {type: categorical, choices: [10000, 100000, 300000]}
learning_starts: {type: categorical, choices: [0, 1000, 5000, 10000]}   # rl-zoo3 also 20000
train_freq: {type: categorical, choices: [1, 2, 4, 8, 16, 32, 64]}
gradient_steps: {same_as: train_freq}
tau: {type: categorical, choices: [0.001, 0.005, 0.01, 0.02, 0.05, 0.08]}
policy_kwargs.net_arch:
  type: categorical
  choices: {small: [64, 64], medium: [256, 256], big: [400, 300]}
