# Near-limit double lane change (issue 11; docs/design.md §8): paper scenario 1's path and speed
# (3.5 m double lane change, L_c = 62 m, 100 km/h held) on a road whose mu is lowered until the path's
# own peak lateral demand is a given fraction d of mu g:
#   a_y,peak = v^2 kappa_max = 771.6 * 5.238e-3 = 4.042 m/s^2 (the built path's exact curvature)
#   mu = a_y,peak / (d g): d = 0.85 -> 0.485, 1.00 -> 0.412, 1.10 -> 0.375, 1.20 -> 0.343,
#                          1.30 -> 0.317, 1.40 -> 0.294
# The env ids HubEV-DLC-NearLimit-085-v0 ... -140-v0 set road.mu so (hubev_gym.families.near_limit).
# The sweep lowers mu rather than shortening L_c: the driver's 0.6 s preview cuts a short lane
# change's curvature peak (at mu = 0.8 the car needed <= 0.70 mu g up to a path demand of 1.6 mu g).
# Below ~0.85 mu g every scheme follows the path with margin (docs/design.md §8's rule for the other
# ids); above 1 the 2-DOF reference's yaw-rate cap (Eq. 6, 0.85 mu g / v) and the tires limit what a
# controlled car can do, and the suite reports the largest demand each policy completes.
# This file's own mu is the d = 1.00 value.
name: dlc_near_limit
description: "Paper scenario 1's double lane change at 100 km/h on a road of mu = 4.06 / (d g): path peak demand d mu g (d per env id, 0.85-1.40)"
vehicle: default
controller: default
family: near_limit

road:
  kind: uniform
  mu: 0.412                       # d = 1.00 (calculation above); the env ids override it
  estimate_scale: 1.0
  estimate_time_constant_s: 0.0

path:
  kind: dlc
  entry_length_m: 50.0            # as dlc_high_mu
  change_length_m: 62.0           # paper scenario 1's path (dlc_high_mu)
  hold_length_m: 25.0             # ISO 3888-1 section 3 length, as dlc_high_mu
  return_length_m: 62.0
  exit_length_m: 60.0
  lateral_offset_m: 3.5           # ISO 3888-1 lane offset
  cones: none
  vehicle_width_m: 1.8
  road_half_width_m: 6.0          # as dlc_high_mu: beyond a two-lane road with shoulders
  lane_half_width_m: 1.75

speed:
  initial_kmh: 100.0
  target_kmh: 100.0
  accel_mps2: 0.0
  start_time_s: 0.0

driver:                           # as dlc_high_mu
  preview_time_s: 0.6
  min_preview_m: 5.0
  steering_rate_max_radps: 0.6
  steering_max_rad: 0.5
  speed_kp_per_s: 1.0
  speed_ki_per_s2: 0.2
  speed_integral_limit_mps2: 0.5
  fx_max_n: 8000.0
  fx_min_n: -8000.0

simulation:
  plant_dt_s: 0.001
  control_dt_s: 0.01
  max_duration_s: 12.0            # 259 m at 27.8 m/s = 9.3 s, plus margin (as dlc_high_mu)

# Not a paper experiment: the vehicle's own permanent-magnet idle model (as every non-paper id).
motor_idle_loss: vehicle
