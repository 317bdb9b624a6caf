# The standard evaluation suite (issue 11): the paper's two scenarios, the held-out random draws,
# the near-limit sweep, the ESC sine-with-dwell series (FMVSS 126 S7.9.4 on A = 19.9 deg: 1.5A in 0.5A
# steps to 13.5A and a final 270 deg run, 26 amplitudes, each direction first), the split-mu launches
# and the motor faults (the four fault ids, and a stuck front-left motor on ice).
#   hubev-leaderboard --suite standard --policies reference stability_only uniform no_control
# Deterministic scenarios run one seed (every seed gives the same episode); HubEV-Random-v0 runs the
# 20 held-out test seeds (hubev_gym.envs.HELD_OUT_SEEDS), which training never uses.
name: standard
description: "Paper scenarios, held-out random draws, near-limit sweep, ESC series, split-mu launch, motor faults"
entries:
  - {env: HubEV-DLC-HighMu-v0, group: paper}
  - {env: HubEV-DLC-LowMu-v0, group: paper}
  - {env: HubEV-Random-v0, group: held-out random, seed: 100000, episodes: 20}
  - {env: HubEV-DLC-NearLimit-085-v0}
  - {env: HubEV-DLC-NearLimit-100-v0}
  - {env: HubEV-DLC-NearLimit-110-v0}
  - {env: HubEV-DLC-NearLimit-120-v0}
  - {env: HubEV-DLC-NearLimit-130-v0}
  - {env: HubEV-DLC-NearLimit-140-v0}
  - {env: HubEV-SplitMu-Launch-v0}
  - {env: HubEV-SplitMu-Launch-Mirrored-v0}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 1.5A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 1.5, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 2.0A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 2.0, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 2.5A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 2.5, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 3.0A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 3.0, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 3.5A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 3.5, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 4.0A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 4.0, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 4.5A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 4.5, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 5.0A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 5.0, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 5.5A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 5.5, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 6.0A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 6.0, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 6.5A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 6.5, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 7.0A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 7.0, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 7.5A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 7.5, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 8.0A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 8.0, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 8.5A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 8.5, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 9.0A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 9.0, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 9.5A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 9.5, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 10.0A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 10.0, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 10.5A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 10.5, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 11.0A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 11.0, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 11.5A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 11.5, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 12.0A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 12.0, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 12.5A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 12.5, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 13.0A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 13.0, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 13.5A left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 13.5, direction: left}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 270 deg left", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 13.5678, direction: left}}}}  # 270 deg / A (A = 19.9 deg)
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 1.5A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 1.5, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 2.0A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 2.0, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 2.5A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 2.5, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 3.0A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 3.0, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 3.5A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 3.5, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 4.0A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 4.0, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 4.5A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 4.5, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 5.0A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 5.0, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 5.5A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 5.5, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 6.0A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 6.0, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 6.5A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 6.5, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 7.0A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 7.0, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 7.5A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 7.5, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 8.0A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 8.0, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 8.5A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 8.5, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 9.0A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 9.0, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 9.5A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 9.5, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 10.0A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 10.0, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 10.5A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 10.5, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 11.0A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 11.0, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 11.5A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 11.5, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 12.0A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 12.0, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 12.5A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 12.5, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 13.0A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 13.0, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 13.5A right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 13.5, direction: right}}}}
  - {env: HubEV-ESC-SineWithDwell-v0, label: "ESC 270 deg right", env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 13.5678, direction: right}}}}  # 270 deg / A (A = 19.9 deg)
  - {env: HubEV-Fault-HighMu-v0}
  - {env: HubEV-Fault-HighMu-Delayed-v0}
  - {env: HubEV-Fault-LowMu-v0}
  - {env: HubEV-Fault-LowMu-Delayed-v0}
  - {env: HubEV-Fault-LowMu-v0, label: "HubEV-Fault-LowMu-v0, fl stuck at 6 s", env_kwargs: {scenario_overrides: {fault: {mode: stuck, wheel: fl, time_s: 6.0}}}}
