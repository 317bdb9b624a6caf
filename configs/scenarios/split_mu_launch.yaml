# Split-mu launch: straight-line full-pedal acceleration with the left wheels on ice (mu 0.2) and
# the right wheels on dry asphalt (mu 0.8). Not a paper scenario: the traction counterpart of the
# split-mu straight braking test (ISO 14512, an open-loop method without pass/fail limits; the
# criteria are hubev_gym/families/split_mu.py's, documented there). The mirrored id
# (split_mu_launch_mirrored.yaml) swaps the sides.
#
# Adhesion per wheel, mu R F_z at the static loads (m g = 1580 * 9.81 = 15500 N, a = 1.04, b = 1.63,
# L = 2.67 m): F_z,front = m g b / (2 L) = 4731 N, F_z,rear = m g a / (2 L) = 3019 N per wheel;
#   low side  (mu 0.2): front 0.2 * 4731 = 946 N = 296 N m,   rear 0.2 * 3019 =  604 N = 189 N m
#   high side (mu 0.8): front 0.8 * 4731 = 3785 N = 1185 N m, rear 0.8 * 3019 = 2415 N = 756 N m
#   (R = 0.313 m; the load sensitivity p_Dx2 = -0.08 and the transfer m a_x h_g / (2 L) =
#   160 N per wheel per 1 m/s^2 to the rear move these by a few percent).
#   Low side in total: 1550 N; both sides: 7750 N.
# Full demand fx_max_n = 8000 N (~0.5 g, as the other scenario files): the even split asks
#   2000 N = 626 N m per wheel, 2.1x the low-side front and 3.3x the low-side rear limit, while the
#   high side could take it (3785 N, 2415 N); 8000 N is above even the 7750 N all four contacts can
#   give together, so no allocation meets the demand, and the yaw moment of a left-right force
#   difference dF is dF * c / 2 = 0.78 m * dF (c = 1.565 m): a select-low split (each wheel at the
#   low side's limit, 3100 N, a = 1.9 m/s^2) gives none, the high side at its limit alone
#   (6200 - 1550 = 4650 N difference) 3640 N m, which only the steering can hold.
# Motors: 1250 N m up to the rated speed of Eq. 10 (n_N = 611 rpm = 64 rad/s = 72 km/h at R), so the
#   envelope never limits 626 N m below the target speed (4 x 1250 / 0.313 = 16 kN).
name: split_mu_launch
description: "Split-mu launch: full-pedal straight-line acceleration 15 -> 60 km/h, left wheels on mu 0.2, right on 0.8"
vehicle: default
controller: default
family: split_mu_launch

road:
  kind: split
  mu: 0.5                         # not under any wheel: the phase-plane band that the report and the
                                  # renderer draw (road.mu) at the mean of the four wheels' mu, the
                                  # mean mu_hat that kappa_c uses (baselines/phase_plane.py)
  mu_left: 0.2                    # ice (the paper's scenario-2 road) for global Y > split_line_y_m
  mu_right: 0.8                   # dry asphalt (the paper's scenario-1 road) below it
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
