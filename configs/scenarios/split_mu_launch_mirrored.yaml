# Mirrored split-mu launch: split_mu_launch.yaml with the sides swapped, the left wheels on dry
# asphalt (mu 0.8) and the right wheels on ice (mu 0.2). Every other value and its calculation is
# that file's (tests/test_split_mu.py checks that the two files differ only in name, description
# and the two side mu); the adhesion per wheel of its comments holds with left and right exchanged.
name: split_mu_launch_mirrored
description: "Split-mu launch, mirrored: full-pedal straight-line acceleration 15 -> 60 km/h, left wheels on mu 0.8, right on 0.2"
vehicle: default
controller: default
family: split_mu_launch

road:
  kind: split
  mu: 0.5                         # not under any wheel: the phase-plane band that the report and the
                                  # renderer draw (road.mu) at the mean of the four wheels' mu, the
                                  # mean mu_hat that kappa_c uses (baselines/phase_plane.py)
  mu_left: 0.8                    # dry asphalt (the paper's scenario-1 road) for global Y > split_line_y_m
  mu_right: 0.2                   # ice (the paper's scenario-2 road) below it
  split_line_y_m: 0.0             # on the path centre line (Y = 0): the left wheels start at
                                  # Y = +0.78 m, the right at -0.78 m, each on its own surface
  estimate_scale: 1.0             # controllers see the true mu under each wheel
  estimate_time_constant_s: 0.0

path:
  kind: straight
  length_m: 150.0                 # the even select-low launch (1.9 m/s^2) reaches 60 km/h after
                                  # (16.67^2 - 4.17^2) / (2 * 1.9) = 69 m and then settles ~5 s;
                                  # a launch below 0.92 m/s^2 does not reach 60 km/h in 150 m
  vehicle_width_m: 1.8            # mid-size car body width (track 1.565 m + tires and body)
  road_half_width_m: 6.0          # off-road: CG more than 6 m from the path ends the episode
  lane_half_width_m: 1.75         # lane = path +/- 1.75 m (a 3.5 m lane): the 1.8 m body touches
                                  # its edge at |lateral error| = 0.85 m (the pass limit)

speed:
  initial_kmh: 15.0               # a rolling start: slip (Eq. 55) is regularised only below
                                  # tire.low_speed_eps_mps = 0.1 m/s (40x below 4.17 m/s), and 15 km/h
                                  # is above the MPC's speed guard mpc.min_speed_mps = 3 m/s, so the
                                  # upper layer runs its own model from the first step
  target_kmh: 60.0                # the paper's scenario-2 final speed; below the PM motor's 72 km/h
                                  # back-EMF limit (a motor may still switch off, idle model pm) and
                                  # the rated speed (constant 1250 N m envelope throughout)
  accel_mps2: 6.0                 # v_ref ramps faster than any launch here (7750 N / 1629 kg =
                                  # 4.8 m/s^2): the PI takes over at the target with v_ref = 60 km/h
  start_time_s: 0.0

driver:
  longitudinal: full_demand       # F_x = fx_max_n until v_x reaches 60 km/h, then the speed PI
  preview_time_s: 0.6             # L_p = 5 m (floor) at 15 km/h, 10 m at 60 km/h
  min_preview_m: 5.0
  steering_rate_max_radps: 0.6    # road wheel, ~34 deg/s = ~550 deg/s at the handwheel (ratio 16)
  steering_max_rad: 0.5           # ~29 deg road-wheel lock
  speed_kp_per_s: 1.0
  speed_ki_per_s2: 0.2
  speed_integral_limit_mps2: 0.5  # |k_i * integral| <= 0.5 m/s^2
  fx_max_n: 8000.0                # full demand: above what the low side can transmit (calculation above)
  fx_min_n: -8000.0

simulation:
  plant_dt_s: 0.001
  control_dt_s: 0.01
  max_duration_s: 25.0            # 150 m at a constant 15 km/h take 36 s: a car that does not
                                  # accelerate ends at the time limit (finite metrics), any launch
                                  # above ~0.1 m/s^2 at the path end

# The vehicle's own permanent-magnet motors, like every non-paper id.
motor_idle_loss: pm
