# ISO 3888-1 double lane change on dry asphalt at 60 km/h, with the standard's cone gates: the
# cone option of the path in use (not a paper scenario).
#
# Path calibration (docs/design.md section 8): the standard's section lengths, lane change over
# section 2 (30 m) and back over section 4 (25 m), lateral offset 3.5 m, quintic changes:
#   kappa_max = 5.7735 h / L_c^2: change 5.7735 * 3.5 / 30^2 = 0.02245 1/m, back 5.7735 * 3.5 / 25^2
#   = 0.03233 1/m.  At 60 km/h = 16.67 m/s (v^2 = 277.8 m^2/s^2):
#   a_y,peak = 277.8 * 0.03233 = 8.98 m/s^2 on the change back -- more than 0.85 mu g = 8.34 m/s^2
#   on mu = 1.0, so the standard's 25 m return is driven over 30 m here (change back = change):
#   a_y,peak = 277.8 * 0.02245 = 6.24 m/s^2 = 0.64 mu g (limit 0.85 mu g = 8.34 m/s^2).
#   Section 1 (15 m, width 1.1 w + 0.25 = 2.23 m) covers the last 15 m of the entry straight,
#   section 3 (25 m, 1.2 w + 0.25 = 2.41 m) the hold, section 5 (15 m, 1.3 w + 0.25 = 2.59 m) the
#   first 15 m of the exit straight (hubev_gym/maneuvers/path.py: cone_layout).
name: iso3888_1_dry
description: "ISO 3888-1 double lane change with cone gates, dry road mu = 1.0, constant 60 km/h"
vehicle: default
controller: default

road:
  kind: uniform
  mu: 1.0
  estimate_scale: 1.0             # controllers see the true mu
  estimate_time_constant_s: 0.0

path:
  kind: dlc
  entry_length_m: 40.0            # settle, then section 1 = the last 15 m
  change_length_m: 30.0           # ISO 3888-1 section 2
  hold_length_m: 25.0             # ISO 3888-1 section 3
  return_length_m: 30.0           # ISO section 4 is 25 m: 0.92 mu g at 60 km/h, so 30 m (above)
  exit_length_m: 40.0             # section 5 = the first 15 m
  lateral_offset_m: 3.5           # ISO 3888-1 lane offset; positive = left first
  cones: iso3888_1
  vehicle_width_m: 1.8            # mid-size car body width (track 1.565 m + tires and body)
  road_half_width_m: 6.0          # off-road: CG more than 6 m from the path (beyond a two-lane road
                                  # with shoulders) ends the episode
  lane_half_width_m: 1.75         # unused with cones (the gates are the corridor)

speed:
  initial_kmh: 60.0
  target_kmh: 60.0
  accel_mps2: 0.0                 # constant speed
  start_time_s: 0.0

driver:
  preview_time_s: 0.6             # L_p = 10 m at 60 km/h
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
  max_duration_s: 14.0            # 165 m at 16.7 m/s = 9.9 s, plus margin
