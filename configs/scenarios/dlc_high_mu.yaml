# Paper scenario 1 (section 5.1): double lane change on a high-adhesion road, mu = 0.8, 100 km/h.
#
# Path calibration (docs/design.md section 8: the path itself may demand at most 0.85 mu g):
#   each lane change is the quintic y = h (10u^3 - 15u^4 + 6u^5), u = (x - x0) / L_c, whose peak
#   curvature is kappa_max = 5.7735 h / L_c^2 (at u = 0.211; the (1 + y'^2)^1.5 term lowers it by 0.3 %).
#   h = 3.5 m, L_c = 62 m:  kappa_max = 5.7735 * 3.5 / 62^2 = 5.257e-3 1/m  (R_min = 190 m)
#   v = 100 km/h = 27.78 m/s:  a_y,peak = v^2 kappa_max = 771.6 * 5.257e-3 = 4.06 m/s^2
#   mu g = 0.8 * 9.81 = 7.85 m/s^2  ->  4.06 / 7.85 = 0.52 mu g  (limit 0.85 mu g = 6.67 m/s^2)
#   i.e. the tires stay far from the limit, as the paper says of this scenario.
#   The change back uses the same length (same peak demand); the hold is 25 m (ISO 3888-1's
#   section 3 length; 0.9 s at 100 km/h). The path is the same as in dlc_low_mu ("the same path",
#   paper section 5.2), where the same geometry gives 0.74 mu g at 60 km/h on mu = 0.2.
#   Path length: 50 + 62 + 25 + 62 + 60 = 259 m (arc length 259.3 m) -> 9.3 s at 100 km/h.
name: dlc_high_mu
description: "Paper scenario 1: double lane change, uniform mu = 0.8, constant 100 km/h (tires far from the limit)"
vehicle: default
controller: default

road:
  kind: uniform
  mu: 0.8
  estimate_scale: 1.0             # controllers see the true mu
  estimate_time_constant_s: 0.0

path:
  kind: dlc
  entry_length_m: 50.0            # 1.8 s straight at 100 km/h before the first change
  change_length_m: 62.0           # L_c: 0.52 mu g peak at 100 km/h (calculation above)
  hold_length_m: 25.0             # ISO 3888-1 section 3 length
  return_length_m: 62.0           # same as the first change
  exit_length_m: 60.0             # 2.2 s of straight to settle after the change back
  lateral_offset_m: 3.5           # ISO 3888-1 lane offset; positive = left first
  cones: none                     # the ISO 3888-1 cones (3.5 m over 30 m) would need 17 m/s^2 = 1.8 g here
  vehicle_width_m: 1.8            # mid-size car body width (track 1.565 m + tires and body)
  road_half_width_m: 6.0          # off-road: CG more than 6 m from the path (beyond a two-lane road
                                  # with shoulders) ends the episode
  lane_half_width_m: 1.75         # lane = path +/- 1.75 m (a 3.5 m lane): the 1.8 m body touches
                                  # its edge at |lateral error| = 0.85 m (counted as a violation)

speed:
  initial_kmh: 100.0
  target_kmh: 100.0
  accel_mps2: 0.0                 # constant speed
  start_time_s: 0.0

driver:
  preview_time_s: 0.6             # L_p = 16.7 m at 100 km/h
  min_preview_m: 5.0
  steering_rate_max_radps: 0.6    # road wheel, ~34 deg/s = ~550 deg/s at the handwheel (ratio 16)
  steering_max_rad: 0.5           # ~29 deg road-wheel lock
  speed_kp_per_s: 1.0
  speed_ki_per_s2: 0.2
  speed_integral_limit_mps2: 0.5  # |k_i * integral| <= 0.5 m/s^2: trims model errors, no overshoot after a lag
  fx_max_n: 8000.0                # ~0.5 g of drive force; motors give 4 x 80 kW / 27.8 m/s = 11.5 kN
  fx_min_n: -8000.0

simulation:
  plant_dt_s: 0.001
  control_dt_s: 0.01
  max_duration_s: 12.0            # 259 m at 27.8 m/s = 9.3 s, plus margin

# The paper's experiment, so the paper's reading of Eq. 7: a motor below the switch-off threshold
# costs nothing (an idealisation; the vehicle file's own model is pm). `hubev-paper` also runs it
# under induction, pm and spinning (README, "The paper's experiments").
motor_idle_loss: ideal-off
