# Dry-to-ice transition with a lagging friction estimate: the road model's "mu changing along the
# path" and "estimate that lags" in one closed loop (not a paper scenario; the paper's motivation for
# anti-slip regulation, section 4.2: "when the estimate lags a surface transition, the commanded
# torque exceeds what the contact can transmit").
#
# Road: mu = 0.8 up to X = 45 m, then 0.25 (packed snow) from there on; the controllers' estimate
# mu_hat follows the true mu under each wheel with a 0.5 s lag, so for ~1 s after the transition
# they believe in more grip than there is.
# Path: the paper scenarios' double lane change (3.5 m offset, L_c = 62 m), entered at 60 km/h
# (16.67 m/s), entirely on snow (the first change starts at X = 50 m):
#   a_y,peak = v^2 kappa_max = 277.8 * 5.257e-3 = 1.46 m/s^2 = 0.60 mu g on mu = 0.25
#   (limit 0.85 mu g = 2.08 m/s^2).
# Speed: 60 km/h held, then +1.5 m/s^2 from t = 2.5 s (X ~ 42 m, just before the snow) to 70 km/h:
# 1.5 m/s^2 is 0.61 mu g on snow, but on top of the 0.60 mu g of cornering the combined demand
# sqrt(0.61^2 + 0.60^2) = 0.86 mu g leaves little margin, and a mu_hat still near 0.8 lets a
# friction-bounded allocation command far more torque per wheel than mu R F_z on snow.
# At 70 km/h the path's peak demand is 378 * 5.257e-3 = 1.99 m/s^2 = 0.81 mu g (limit 0.85 mu g).
name: dlc_mu_drop
description: "Double lane change after a dry-to-snow transition (0.8 -> 0.25 at X = 45 m), mu_hat lagging 0.5 s, 60 -> 70 km/h"
vehicle: default
controller: default

road:
  kind: segments
  mu: 0.8                         # dry asphalt before the transition
  segment_starts_m: [45.0]
  segment_mu: [0.25]              # packed snow from X = 45 m on
  estimate_scale: 1.0
  estimate_time_constant_s: 0.5   # mu_hat lags the transition by 0.5 s (~8 m at 60 km/h)

path:
  kind: dlc
  entry_length_m: 50.0            # the transition at X = 45 m is 5 m before the first change
  change_length_m: 62.0           # L_c: 0.60 mu g at 60 km/h, 0.81 mu g at 70 km/h on snow (above)
  hold_length_m: 25.0             # ISO 3888-1 section 3 length
  return_length_m: 62.0           # same as the first change
  exit_length_m: 60.0             # ~3 s of straight to settle after the change back
  lateral_offset_m: 3.5           # ISO 3888-1 lane offset; positive = left first
  cones: none
  vehicle_width_m: 1.8            # mid-size car body width (track 1.565 m + tires and body)
  road_half_width_m: 6.0          # off-road: CG more than 6 m from the path (beyond a two-lane road
                                  # with shoulders) ends the episode
  lane_half_width_m: 1.75         # lane = path +/- 1.75 m (a 3.5 m lane): the 1.8 m body touches
                                  # its edge at |lateral error| = 0.85 m (counted as a violation)

speed:
  initial_kmh: 60.0
  target_kmh: 70.0
  accel_mps2: 1.5               # 0.61 mu g on snow (calculation above)
  start_time_s: 2.5             # X ~ 42 m, just before the snow

driver:
  preview_time_s: 0.6             # L_p = 10-12 m at 60-70 km/h
  min_preview_m: 5.0
  steering_rate_max_radps: 0.6    # road wheel, ~34 deg/s = ~550 deg/s at the handwheel (ratio 16)
  steering_max_rad: 0.5           # ~29 deg road-wheel lock
  speed_kp_per_s: 1.0
  speed_ki_per_s2: 0.2
  speed_integral_limit_mps2: 0.5  # |k_i * integral| <= 0.5 m/s^2: trims model errors, no overshoot after a lag
  fx_max_n: 8000.0                # ~0.5 g of drive force
  fx_min_n: -8000.0

simulation:
  plant_dt_s: 0.001
  control_dt_s: 0.01
  max_duration_s: 20.0            # 259 m in ~14 s at 60-70 km/h, plus margin
