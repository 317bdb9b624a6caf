# Template of HubEV-Random-v0 (hubev_gym/envs/randomization.py): every reset replaces the road mu,
# the estimate scale, the lane-change offset and side, the speed profile and the vehicle mass by a
# draw from the documented ranges; the rest (path lengths, driver, time step) is this file.
#
# Speeds: the final speed is chosen so that the path demands r = 0.4 .. 0.85 mu g at its peak
# curvature (docs/design.md section 8), v_f = sqrt(r mu g / kappa_max), kappa_max = 5.7735 |h| / L_c^2;
# e.g. mu = 0.2, r = 0.4, h = 4.0 m: kappa = 6.01e-3 1/m, v_f = sqrt(0.4 * 1.962 / 6.01e-3)
# = 11.4 m/s = 41 km/h; mu = 1.0, r = 0.85, h = 2.5 m: 47 m/s, clipped to 120 km/h.
# Duration: 259 m at the slowest start (30 km/h = 8.3 m/s) takes 31 s; max_duration_s = 35 s.
# Ramp: starts at 2 s (17 .. 67 m: before or inside the first change, depending on the speed).
name: random_dlc
description: "Training template of HubEV-Random-v0: double lane change; mu, estimate, offset, speeds and mass drawn per episode"
vehicle: default
controller: default

road:
  kind: uniform
  mu: 0.2                         # mu and estimate_scale are replaced by the draw
  estimate_scale: 1.0
  estimate_time_constant_s: 0.0

path:                             # the paper scenarios' geometry; the offset is drawn
  kind: dlc
  entry_length_m: 50.0
  change_length_m: 62.0           # L_c: the speed is drawn against it (calculation above)
  hold_length_m: 25.0             # ISO 3888-1 section 3 length
  return_length_m: 62.0
  exit_length_m: 60.0
  lateral_offset_m: 3.5           # replaced by the draw (2.5 .. 4.0 m, either side)
  cones: none
  vehicle_width_m: 1.8            # mid-size car body width (track 1.565 m + tires and body)
  road_half_width_m: 6.0          # off-road: CG more than 6 m from the path (beyond a two-lane road
                                  # with shoulders) ends the episode
  lane_half_width_m: 1.75         # lane = path +/- 1.75 m (a 3.5 m lane): the 1.8 m body touches
                                  # its edge at |lateral error| = 0.85 m (counted as a violation)

speed:
  initial_kmh: 40.0
  target_kmh: 60.0
  accel_mps2: 2.9                 # the speed block is replaced by the draw
  start_time_s: 2.0               # ramp start (kept)

driver:
  preview_time_s: 0.6             # L_p = 6.7 m at 40 km/h, 10 m at 60 km/h
  min_preview_m: 5.0
  steering_rate_max_radps: 0.6    # road wheel, ~34 deg/s = ~550 deg/s at the handwheel (ratio 16)
  steering_max_rad: 0.5           # ~29 deg road-wheel lock
  speed_kp_per_s: 1.0
  speed_ki_per_s2: 0.2
  speed_integral_limit_mps2: 0.5  # |k_i * integral| <= 0.5 m/s^2: trims model errors, no overshoot after a lag
  fx_max_n: 8000.0                # ~0.5 g of drive force (the motors give 4 x 1250 / 0.313 = 16 kN)
  fx_min_n: -8000.0

simulation:
  plant_dt_s: 0.001
  control_dt_s: 0.01
  max_duration_s: 35.0            # 259 m at 30 km/h takes 31 s
