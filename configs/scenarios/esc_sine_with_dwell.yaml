# ESC sine-with-dwell test: FMVSS No. 126 (49 CFR 571.126) S7.9 / UN R140 Annex 3, on a dry road.
#
# Open-loop handwheel program (hubev_gym/maneuvers/steering.py): 0.7 Hz sine, 500 ms dwell at the
# second peak, amplitude = amplitude_factor x A. A is the handwheel angle that gives 0.3 g in the
# slowly increasing steer at 80 km/h (S7.6), found on this vehicle by hubev_gym/families/esc/sis.py at env
# construction (reference_angle_deg: null; cached per vehicle setup):
#   A = 19.9 deg on configs/vehicles/default.yaml with steering ratio 16 (regression slope
#   0.0163 g/deg, intercept -0.024 g: the lateral acceleration lags the 13.5 deg/s ramp by 0.11 s;
#   a quasi-static 1 deg/s ramp gives 18.1 deg, the angle of a steady 0.3 g, tests/test_sine_with_dwell.py)
#   (python -c "from hubev_gym.config import load_scenario; from hubev_gym.families.esc.sis import reference_angle_deg; print(reference_angle_deg(load_scenario('esc_sine_with_dwell')))")
# Amplitude series (S7.9.4, hubev_gym.maneuvers.steering.amplitude_series): 1.5A = 29.9 deg in 0.5A steps;
# 6.5A = 129.4 deg < 270 deg, so the steps continue to 13.5A = 268.7 deg and the final run is 270 deg (26 runs).
# Select the amplitude and the direction with
#   gym.make("HubEV-ESC-SineWithDwell-v0", scenario_overrides={"steering": {"amplitude_factor": 6.5, "direction": "right"}})
# and the road with scenario_overrides={"road": {"mu": 0.5}} (or the env option mu=0.5).
#
# Timing: settle 0.5 s (free rolling from 80.5 km/h, pedal released), BOS = 0.5 s, COS = BOS +
# 1/0.7 + 0.5 = 2.429 s; the measuring times COS + 1.00 s and COS + 1.75 s (S5.2.1, S5.2.2) and
# BOS + 1.07 s (S5.2.3; the criteria take BOS and COS from the filtered data, S7.11.6, S7.11.7);
# the episode is completed at COS + 2.5 s = 4.929 s (steering.run_after_completion_s).
# Coasting at ~80 km/h (drag, rolling resistance and the pm motors' no-load loss: they cannot switch
# off above 72 km/h) takes ~0.85 km/h per second, so the speed at BOS is 80.1 km/h (S7.9.2: 80 +/- 2 km/h).
name: esc_sine_with_dwell
description: "ESC sine with dwell (FMVSS No. 126 S7.9 / UN R140): 0.7 Hz, 500 ms dwell, 80 km/h coasting, dry road mu = 1.0"
vehicle: default
controller: default
family: sine_with_dwell

road:
  kind: uniform
  mu: 1.0                         # S6.2.2: dry, peak braking coefficient 0.9; the repo's dry road is 1.0
  estimate_scale: 1.0             # controllers see the true mu
  estimate_time_constant_s: 0.0

path:
  kind: straight                  # the car's initial straight path: lateral displacement is measured from it
  length_m: 150.0                 # 4.9 s at 22.3 m/s = 110 m: the episode ends by time (COS + 2.5 s), never by station
  road_half_width_m: 50.0         # wide test pad: a car that spins still runs to the end of the test
  lane_half_width_m: 40.0         # no lane: the env's end_on_boundary must not end the run

speed:
  initial_kmh: 80.5               # S7.9.2 80 +/- 2 km/h at BOS: 80.1 km/h after 0.5 s of coasting (above)
  target_kmh: 80.5
  accel_mps2: 0.0
  start_time_s: 0.0

driver:                           # only measures (station, lateral error): the program steers
  preview_time_s: 0.6             # as the other scenarios (unused for steering here)
  min_preview_m: 5.0
  steering_rate_max_radps: 0.6
  steering_max_rad: 0.5
  speed_kp_per_s: 1.0
  speed_ki_per_s2: 0.2
  speed_integral_limit_mps2: 0.5
  fx_max_n: 8000.0                # ~0.5 g of drive force (the SIS's speed control uses it)
  fx_min_n: -8000.0
  longitudinal: coast             # S7.9.2: throttle released before the steer; F_x = 0

steering:
  kind: sine_with_dwell
  start_time_s: 0.5               # BOS after the settle period
  direction: left                 # counter-clockwise first (S7.9: one series each way)
  steering_ratio: 16.0            # handwheel / road wheel, as the driver comments of every scenario assume
  frequency_hz: 0.7               # S7.9.1
  dwell_s: 0.5                    # S7.9.1: 500 ms delay at the second peak
  amplitude_factor: 5.0           # default run: 5A, the smallest amplitude the 1.83 m criterion applies to (S5.2.3)
  reference_angle_deg: null       # A by the SIS on the plant (19.9 deg, above); a number pins it
  run_after_completion_s: 2.5     # >= 1.75 s, the last measuring time (S5.2.2), plus 0.75 s to see the decay

simulation:
  plant_dt_s: 0.001
  control_dt_s: 0.01
  max_duration_s: 5.5             # the program's end 4.929 s, plus margin (checked by the loader)
  sideslip_limit_deg: 60.0        # relaxed (15 deg elsewhere): a car that does not pass still runs
                                  # through the measuring times unless it is clearly spun
  heading_error_limit_deg: 120.0  # relaxed (60 deg elsewhere); the straight path is along x

motor_idle_loss: vehicle          # the vehicle's pm model (the non-paper ids' default)
