# US EPA UDDS (FTP-72) on a straight, dry road: the driver follows the cycle's speed trace (speed PI with
# the trace's acceleration as feed-forward, hubev_gym/maneuvers/driver.py); the episode ends at the
# cycle's end (1369 s). Friction brakes blended with regeneration and a resistive pack
# (configs/vehicles/default.yaml brakes / battery defaults: hubev_gym/config/vehicle.py).
# The table: hubev_gym/data/cycles (hubev_gym/maneuvers/cycle.py), 11.990 km.
name: cycle_udds
description: "US EPA UDDS (FTP-72) on a straight dry road (mu 0.9), blended friction brakes, resistive pack"
vehicle: default
controller: default
family: drive_cycle
cycle:
  name: udds
braking: blended
battery: pack

road:
  kind: uniform
  mu: 0.9                         # dry asphalt
  estimate_scale: 1.0
  estimate_time_constant_s: 0.0

path:
  kind: straight
  length_m: 13400.0            # the cycle's distance + 10 % + 200 m: the trace, not the path, ends the episode
  vehicle_width_m: 1.8
  road_half_width_m: 6.0
  lane_half_width_m: 1.75

speed:                            # replaced by the cycle's trace (the schema asks for a profile)
  initial_kmh: 1.0
  target_kmh: 1.0
  accel_mps2: 0.0
  start_time_s: 0.0

driver:
  preview_time_s: 0.6
  min_preview_m: 5.0
  steering_rate_max_radps: 0.6
  steering_max_rad: 0.5
  speed_kp_per_s: 1.0             # with the trace's a_ref as feed-forward (the WLTP band is +-2 km/h)
  speed_ki_per_s2: 0.2
  speed_integral_limit_mps2: 0.5
  fx_max_n: 8000.0                # ~0.5 g: above the cycles' peak demand (US06 ~3.8 m/s^2 = 6.2 kN)
  fx_min_n: -8000.0

simulation:
  plant_dt_s: 0.001
  control_dt_s: 0.01
  max_duration_s: 1374.0           # the cycle's 1369 s and a margin (the trace ends the episode)

motor_idle_loss: pm
