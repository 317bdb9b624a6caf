# Motor-fault family (docs/design.md §14), the heavy case of the HubEV-Fault-Accel-*-v0 ids: a motor
# fails at peak torque, at speed under hard acceleration, and the driver holds the handwheel for
# 1 s before correcting. The ids pick the mode (scenario_overrides); this file's default is `open`.
#
# Why a straight: the driver's hold (fault.driver_reaction_s) applies to the healthy twin too, so
# that the score's difference is the fault's alone; holding the handwheel is what a driver does
# anyway on a straight, so the healthy twin stays on its path. In a lane change it does not: on
# fault_dlc_accel.yaml (the same fault mid-corner) the healthy twin's 1 s hold alone takes the body
# 1.7-2.9 m off the path within 2 s for every allocation (docs: the motor-fault family), and a
# constant-radius path, where a hold is again what the driver does, does not exist yet.
#
# Road: dry asphalt, mu = 1.0 (as iso3888_1_dry.yaml). Path: straight, 250 m.
# Speed: 40 km/h, then from 0.5 s a 4.5 m/s^2 ramp (0.46 g) to 120 km/h (reached at 5.44 s,
#   station ~115 m; the path's end at ~9.5 s).
#   Drive force asked at 85 km/h: m_eq a + aero + rolling = (1580 + 4 * 1.2 / 0.313^2) * 4.5
#   + 0.5 * 1.206 * 0.66 * 23.6^2 + 186 = 7330 + 222 + 186 = 7740 N (the driver's cap 8000 N):
#   ~605 N m per wheel evenly split; the rear wheels carry more load under acceleration
#   (0.5 * 1580 * 4.5 * 0.542 / 2.67 = 722 N more each), so a load-following allocation gives them
#   more. The Eq. 10 limit at 23.6 m/s (75.4 rad/s): 80 kW / 75.4 = 1061 N m.
# Fault: at 3.8 s (~85 km/h, the car ~6 km/h behind v_ref, ~63 m), the rear-right motor, while it
#   drives ~540-640 N m. Announced 0.15 s after it (hubev_gym.envs.FAULT_DETECTION_DELAY_S); the
#   driver holds the handwheel for 1.0 s from the fault (hubev_gym.config.DRIVER_REACTION_S), then
#   steers again.
# Idle model: the vehicle file's own, pm (the PM machine whose diodes rectify in mode `generating`).
name: fault_straight_accel
description: "Heavy motor fault: rear-right motor fails at 3.8 s under 0.46 g acceleration at 85 km/h, mu = 1.0, straight, driver holds 1 s"
vehicle: default
controller: default

road:
  kind: uniform
  mu: 1.0                         # dry asphalt
  estimate_scale: 1.0             # controllers see the true mu
  estimate_time_constant_s: 0.0

path:
  kind: straight
  length_m: 250.0                 # the ramp to 120 km/h and ~4 s at it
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
  max_duration_s: 12.0            # ~9.5 s at the profile, plus margin

motor_idle_loss: vehicle

family: motor_fault
fault:
  mode: open                      # the ids override it
  wheel: rr                       # a rear wheel: the loaded axle under acceleration
  time_s: 3.8                     # under hard acceleration at ~85 km/h (calculation above)
  derate_factor: 0.5              # mode derated only
  detection_delay_s: 0.15         # hubev_gym.envs.FAULT_DETECTION_DELAY_S
  driver_reaction_s: 1.0          # hubev_gym.config.DRIVER_REACTION_S
  score_window_s: 2.0             # the fault_window_* metrics: hold + as long again to correct
