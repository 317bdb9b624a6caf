# hubev-tune --algo ppo: the search space (agents/tune.py documents the keys). rl-zoo3's
# sample_ppo_params (rl_zoo3/hyperparams_opt.py) on top of configs/agents/ppo.yaml; each key is a
# key of that file's block (dotted: inside policy_kwargs), every other key keeps the file's value.
# gamma and gae_lambda are searched as 1 - x on a log scale, as rl-zoo3 does: gamma 0.97..0.9999
# = a horizon of 0.33..100 s at 10 ms steps.
learning_rate: {type: float, low: 1.0e-5, high: 2.0e-3, log: true}
n_steps: {type: categorical, choices: [64, 128, 256, 512, 1024, 2048]}  # per env; rl-zoo3 also 32
batch_size: {type: categorical, choices: [32, 64, 128, 256, 512]}
gamma: {type: float, low: 1.0e-4, high: 0.03, log: true, one_minus: true}
gae_lambda: {type: float, low: 1.0e-4, high: 0.1, log: true, one_minus: true}
ent_coef: {type: float, low: 1.0e-8, high: 0.1, log: true}
clip_range: {type: categorical, choices: [0.1, 0.2, 0.3, 0.4]}
n_epochs: {type: categorical, choices: [1, 5, 10, 20]}
max_grad_norm: {type: float, low: 0.3, high: 2.0}
policy_kwargs.net_arch:
  type: categorical
  choices:                      # rl-zoo3's three, plus the shipped 128 x 128
    tiny: {pi: [64], vf: [64]}
    small: {pi: [64, 64], vf: [64, 64]}
    shipped: {pi: [128, 128], vf: [128, 128]}
    medium: {pi: [256, 256], vf: [256, 256]}
policy_kwargs.activation_fn: {type: categorical, choices: [tanh, relu]}
# not in rl-zoo3's PPO sampler: the initial action std exp(x) matters here (the shipped -2 =
# 0.14 action units); rl-zoo3 searches -4..1 for SAC
policy_kwargs.log_std_init: {type: float, low: -4.0, high: 0.0}
