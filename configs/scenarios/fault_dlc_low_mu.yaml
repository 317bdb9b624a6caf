# Motor-fault family (docs/design.md §14) on paper scenario 2's path and ramp: a copy of
# dlc_low_mu.yaml (every other value and its source below, unchanged) plus `family` and `fault`.
#
# Default fault: the rear-left motor goes `open` (inverter off) at t = 5.5 s.
#   The ramp starts at t = 4.0 s (station 44.4 m); the first lane change begins at station 50 m
#   (t ~ 4.5 s). By the reference speed v_ref = 11.1 + 2.9 (t - 4) m/s the car is at station
#   44.4 + 11.1 * 1.5 + 0.5 * 2.9 * 1.5^2 = 64 m at t = 5.5 s: u = 0.23 of the first change, at
#   its peak curvature (u = 0.211), with the traction demand above mu g (the ramp): the fault
#   hits where the friction circle is fullest. (The real car is slower than v_ref, the wheels
#   being held at the adhesion limit; it is still inside the first change, 50 ... 112 m.)
#   detection_delay_s = 0 (announced at once); HubEV-Fault-LowMu-Delayed-v0 overrides it.
#
# Paper scenario 2 (section 5.2): double lane change on a low-adhesion (icy / snowy) road, mu = 0.2,
# accelerating from 40 km/h to 60 km/h on "the same double-lane-change path as in Scenario 1".
#
# Path calibration (docs/design.md section 8: the path itself may demand at most 0.85 mu g):
#   same path as dlc_high_mu: quintic lane changes y = h (10u^3 - 15u^4 + 6u^5), h = 3.5 m,
#   L_c = 62 m  ->  kappa_max = 5.7735 h / L_c^2 = 5.7735 * 3.5 / 62^2 = 5.257e-3 1/m.
#   Checked at the profile's MAXIMUM speed 60 km/h = 16.67 m/s (conservative: the reference reaches
#   60 km/h 27 m into the first change, and the change back is driven at 60 km/h):
#   a_y,peak = 277.8 * 5.257e-3 = 1.46 m/s^2;  mu g = 0.2 * 9.81 = 1.962 m/s^2
#   -> 1.46 / 1.962 = 0.74 mu g  (limit 0.85 mu g = 1.668 m/s^2): followable, but only
#   sqrt(1 - 0.74^2) = 0.67 of the friction is left for traction while cornering.
#   (The ISO 3888-1 cone track, a 3.5 m offset over 30 m, would need 6.2 m/s^2 = 3.2 mu g at 60 km/h.)
#
# Traction demand (why the wheels spin without anti-slip control):
#   the ramp asks a = 2.9 m/s^2 (0.3 g) > mu g = 1.96 m/s^2: no allocation can transmit it.
#   Drive force the driver demands during the ramp at 60 km/h (driver.py feed-forward):
#     m_eq a + F_aero + F_roll = (1580 + 4 * 1.2 / 0.313^2) * 2.9 + 111 + 186
#                              = 1629 * 2.9 + 297 = 5021 N  (m a alone = 1580 * 2.9 = 4582 N)
#   uniform allocation: T_i = F_x R / 4 = 5021 * 0.313 / 4 = 393 N m per wheel (m a R / 4 = 359 N m),
#   i.e. 1255 N of drive force per wheel against the adhesion limit mu F_z at the static loads:
#     front: 0.2 * 4731 N = 946 N (296 N m),  rear: 0.2 * 3019 N = 604 N (189 N m)
#   (with the tire's load sensitivity p_Dx2 = -0.08: 932 N front, 616 N rear; the longitudinal load
#   transfer at the achievable 1.96 m/s^2 moves only 0.5 * 1580 * 1.96 * 0.542 / 2.67 = 314 N per
#   wheel to the rear: rear limit ~ 670 N). All four wheels are driven beyond their limit (rear ones
#   by ~2x), more so in the lane change where lateral force uses 74 % of the friction: without
#   anti-slip regulation the wheels spin (paper Fig. 15: slip ratios > 0.3 without control).
#   The ramp starts at t = 4.0 s, at station 40/3.6 * 4.0 = 44.4 m, 5.6 m before the first lane
#   change begins (x = 50 m), and would end 1.92 s / 26.6 m later, inside the first change.
name: fault_dlc_low_mu
description: "Motor fault on paper scenario 2: rear-left motor open at 5.5 s in the first lane change, mu = 0.2, 40 -> 60 km/h"
vehicle: default
controller: default

road:
  kind: uniform
  mu: 0.2
  estimate_scale: 1.0             # controllers see the true mu
  estimate_time_constant_s: 0.0

path:                             # identical to dlc_high_mu ("the same path")
  kind: dlc
  entry_length_m: 50.0
  change_length_m: 62.0           # L_c: 0.74 mu g peak at 60 km/h (calculation above)
  hold_length_m: 25.0             # ISO 3888-1 section 3 length
  return_length_m: 62.0
  exit_length_m: 60.0
  lateral_offset_m: 3.5           # ISO 3888-1 lane offset; positive = left first
  cones: none
  vehicle_width_m: 1.8            # mid-size car body width (track 1.565 m + tires and body)
  road_half_width_m: 6.0          # off-road: CG more than 6 m from the path (beyond a two-lane road
                                  # with shoulders) ends the episode
  lane_half_width_m: 1.75         # lane = path +/- 1.75 m (a 3.5 m lane): the 1.8 m body touches
                                  # its edge at |lateral error| = 0.85 m (counted as a violation)

speed:
  initial_kmh: 40.0
  target_kmh: 60.0
  accel_mps2: 2.9                 # 0.3 g > mu g = 1.96 m/s^2 (traction demand above the limit)
  start_time_s: 4.0               # ramp starts at station 44.4 m, just before the first change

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
  max_duration_s: 25.0            # v_ref covers the 259 m in 17.2 s; 25 s lets even a car stuck at
                                  # 40 km/h (23.3 s) finish

# The paper's experiment, so the paper's reading of Eq. 7: a motor below the switch-off threshold
# costs nothing (an idealisation; the vehicle file's own model is pm). `hubev-paper` also runs it
# under induction, pm and spinning (README, "The paper's experiments").
motor_idle_loss: ideal-off

family: motor_fault
fault:
  mode: open                      # inverter off: no electromagnetic torque (ideal-off: exactly 0 N m)
  wheel: rl                       # rear left: the inner rear wheel of the first (left) lane change
  time_s: 5.5                     # inside the first lane change (calculation above)
  derate_factor: 0.5              # used by mode derated only (half the Eq. 10 limit)
  detection_delay_s: 0.0          # announced at once (the Delayed ids override it)
