# Motor-fault family (docs/design.md §14), the heavy case mid-corner: a motor fails at peak torque
# in the first lane change under hard acceleration at speed, and the driver holds the handwheel for
# 1 s before correcting. No env id runs it: the hold applies to the healthy twin too (so the score's
# difference is the fault's), and in a lane change a 1 s hold alone takes the healthy car 1.7-2.9 m
# off the path within 2 s for every allocation, so the lateral difference measures the hold's
# geometry more than the fault. The HubEV-Fault-Accel-*-v0 ids run the same fault on a straight
# (fault_straight_accel.yaml). Other modes: scenario_overrides {"fault": {"mode": ...}}.
#
# Path: paper scenario 1's double lane change (dlc_high_mu.yaml: quintic changes, h = 3.5 m,
#   L_c = 62 m, kappa_max = 5.257e-3 1/m at u = 0.211, i.e. station 50 + 0.211 * 62 = 63 m).
# Road: dry asphalt, mu = 1.0 (as iso3888_1_dry.yaml), so hard acceleration and cornering fit together.
# Speed: 40 km/h, then from 0.5 s a 4.5 m/s^2 ramp (0.46 g) to 120 km/h.
#   Station at the ramp's start 11.11 * 0.5 = 5.6 m; the first change's peak curvature (63 m) is
#   reached when 5.6 + 11.11 t' + 2.25 t'^2 = 63, t' = 3.15 s: t = 3.65 s at v_ref = 25.3 m/s (91 km/h).
#   There a_y = 25.3^2 * 5.257e-3 = 3.37 m/s^2 and a_x = 4.5 m/s^2: 5.6 m/s^2 = 0.57 mu g.
#   Drive force asked: m_eq a + aero + rolling = (1580 + 4 * 1.2 / 0.313^2) * 4.5 + 0.5 * 1.206 * 0.66
#   * 25.3^2 + 186 = 7330 + 255 + 186 = 7770 N (the driver's cap 8000 N): ~610 N m per wheel evenly
#   split, more on the loaded outer rear; the Eq. 10 limit there is 80 kW / 80.9 rad/s = 989 N m.
#   120 km/h is reached at t = 5.44 s (station 115 m, in the hold): the change back at 33.3 m/s asks
#   a_y = 33.3^2 * 5.257e-3 = 5.84 m/s^2 = 0.60 mu g (limit 0.85 mu g). Path 259 m: ~9.8 s.
# Fault: at 3.8 s (the car runs ~6 km/h behind v_ref: 63 m, the peak curvature, at 3.8 s, 85 km/h), the
#   rear-right motor: the outer rear wheel of the first (left) change, the most loaded wheel under
#   acceleration and cornering, so the one an allocation that follows the loads gives the most torque.
#   Announced 0.15 s after it (hubev_gym.envs.FAULT_DETECTION_DELAY_S); the driver holds the handwheel
#   for 1.0 s from the fault (hubev_gym.config.DRIVER_REACTION_S: Green 2000 and the crosswind
#   steering-reaction literature, see its docstring), then steers again.
# Idle model: the vehicle file's own, pm (the PM machine whose diodes rectify in mode `generating`).
name: fault_dlc_accel
description: "Heavy motor fault: rear-right motor fails at 3.8 s mid-corner under 0.46 g acceleration, mu = 1.0, 40 -> 120 km/h, driver holds 1 s"
vehicle: default
controller: default

road:
  kind: uniform
  mu: 1.0                         # dry asphalt
  estimate_scale: 1.0             # controllers see the true mu
  estimate_time_constant_s: 0.0

path:                             # identical to dlc_high_mu
  kind: dlc
  entry_length_m: 50.0
  change_length_m: 62.0
  hold_length_m: 25.0             # ISO 3888-1 section 3 length
  return_length_m: 62.0
  exit_length_m: 60.0
  lateral_offset_m: 3.5           # ISO 3888-1 lane offset; positive = left first
  cones: none
  vehicle_width_m: 1.8            # mid-size car body width (track 1.565 m + tires and body)
  road_half_width_m: 6.0          # off-road: CG more than 6 m from the path ends the episode
  lane_half_width_m: 1.75         # a 3.5 m lane: the body touches its edge at |e| = 0.85 m

speed:
  initial_kmh: 40.0
  target_kmh: 120.0
  accel_mps2: 4.5                 # 0.46 g (calculation above)
  start_time_s: 0.5

driver:
  preview_time_s: 0.6
  min_preview_m: 5.0
  steering_rate_max_radps: 0.6    # road wheel, ~34 deg/s = ~550 deg/s at the handwheel (ratio 16)
  steering_max_rad: 0.5           # ~29 deg road-wheel lock
  speed_kp_per_s: 1.0
  speed_ki_per_s2: 0.2
  speed_integral_limit_mps2: 0.5
  fx_max_n: 8000.0                # ~0.5 g of drive force
  fx_min_n: -8000.0

simulation:
  plant_dt_s: 0.001
  control_dt_s: 0.01
  max_duration_s: 14.0            # ~9.8 s at the profile, plus margin

motor_idle_loss: vehicle

family: motor_fault
fault:
  mode: open                      # the ids override it
  wheel: rr                       # outer rear of the first (left) change, the most loaded wheel
  time_s: 3.8                     # mid-corner under acceleration (calculation above)
  derate_factor: 0.5              # mode derated only
  detection_delay_s: 0.15         # hubev_gym.envs.FAULT_DETECTION_DELAY_S
  driver_reaction_s: 1.0          # hubev_gym.config.DRIVER_REACTION_S
  score_window_s: 2.0             # the fault_window_* metrics: hold + as long again to correct
