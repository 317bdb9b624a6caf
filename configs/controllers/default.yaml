# Upper layer: 2-DOF reference model (Eq. 1-6) and incremental yaw-moment MPC (Eq. 11-34).
name: default

reference_model:
  # Axle cornering stiffness C_f, C_r of Eq. 2 = 2 x the tire model's K_y,alpha at the static wheel
  # loads of configs/vehicles/default.yaml (4731 N front, 3019 N rear); checked by a test.
  cornering_stiffness_front_npr: 140209.0
  cornering_stiffness_rear_npr: 105698.0
  lateral_accel_margin: 0.85      # Eq. 6: |gamma_d| <= 0.85 mu g / v
  min_speed_mps: 1.0              # guard of every 1/v (docs/design.md section 6)

mpc:
  sample_time_s: 0.01             # T_s = the environment's control step
  prediction_horizon: 20          # N_p: 0.2 s, ~ the yaw-mode settling time at 100 km/h
  control_horizon: 5              # N_c
  weight_sideslip: 0.0            # q for beta (beta_d = 0); 0 = yaw-rate tracking only (see README)
  weight_yaw_rate: 1.0            # q for gamma [1/(rad/s)^2]
  weight_increment: 1.0e-9        # w for Delta u [1/(N m)^2]: 100 N m increments cost like 3 mrad/s error
  yaw_moment_max_nm: 4000.0       # |Delta M_z| <= u_max (Eq. 31); ~ what 4 x 1250 N m across c/2 R gives on mu = 0.3
  yaw_moment_increment_max_nm: 200.0  # |Delta u| per step (Eq. 30): 20 kN m/s, within a 15 ms motor lag
  discretization: euler           # Eq. 17-18 (paper); 'exact' uses the matrix exponential
  min_speed_mps: 3.0              # below this the 2-DOF matrices are evaluated at 3 m/s
  unconstrained_shortcut: true    # skip piqp when the unconstrained optimum meets Eq. 30-31 (exact for a convex QP)

# Lower layer: torque distribution QP (Eq. 35-48), phase-plane weight (Eq. 49-54), ASR (Eq. 55-60).
allocation:
  wheel_weights: [1.0, 1.0, 1.25, 1.25]  # sigma_i of Eq. 39: rear utilisation counts 25 % more (the
                                  # paper: "increasing the rear-wheel weights helps handling stability";
                                  # the rear tires carry the yaw-damping side force)
  kappa_c_min: 0.02                 # floor on kappa_c (docs/design.md section 7): J strictly convex, so the
                                  # optimum is unique and moves continuously (Eq. 41 at kappa_c = 0 is an LP)
  normalisation: even_split       # J_1 and J_2 each divided by their value at the even split of the same
                                  # demand (docs/design.md section 7: both O(1), kappa_c blends); 'none' = Eq. 41 literally
  loss_eval_min_torque_nm: 20.0   # g_i of Eq. 9 evaluated at |T| >= 20 N m (1.6 % of peak): eta -> 0 at T -> 0
  loss_coefficient_max_w_per_nm: 200.0  # |g_i| clamp (docs/design.md section 7); the map's g at 20 N m, 1600 rpm is ~120
  wheel_load_floor_n: 100.0       # F_z floor in H of Eq. 39 (a lifted wheel: bound 0, weight finite)
  solver: exact                   # KKT enumeration (exact); 'piqp' = the paper's primal-dual interior point

phase_plane:
  # Eq. 49: |beta_dot + K1 A* (beta - Delta_d)| = K2 B*. The paper gives no numbers; these are fitted
  # to phase portraits of a nonlinear single-track model with this project's tire (static loads,
  # open loop, unstable = |beta| > 15 deg within 8 s), `python -m baselines.phase_plane_calibration`.
  # Design speed 60 km/h (scenario 2, where the weight matters; at 100 km/h A* = 6.40, B* = 1.083,
  # p1 = 0.91, p2 = 0.92). Grid classification accuracy 0.90-0.95 on mu 0.2, 0.94-0.98 on mu >= 0.6.
  # The double-line form of He, Crolla et al. (Proc. IMechE D 220, 2006), |B1 beta_dot + B2 beta| <= 1.
  slope_per_s: 7.30               # A* on the standard road mu = 1 (fitted; weakly determined, see script)
  half_width_radps: 1.375         # B* on mu = 1 (robust to +-3 %)
  k1_exponent: 0.70               # K1 = mu^0.70 (max fit error 11 % over mu 0.2-1)
  k2_exponent: 0.85               # K2 = mu^0.85 (max fit error 3 %): on mu 0.2 B = 0.35 rad/s
  steer_shift: 0.92               # Delta_d = 0.92 delta_f (fit of the steered portraits, residual 0.23 deg)
  coordination_ratio: 0.5         # xi of Eq. 52: on mu 0.2 the band that is >= 99 % stable is
                                  # 0.54-0.62 of B wide, so the coordination region starts inside it
  min_mu: 0.1                     # K1, K2 evaluated at mu_hat >= 0.1

anti_slip:
  # Our tire's longitudinal force peaks at kappa = 0.145 mu (0.029 on mu = 0.2, 0.115 on mu = 0.8;
  # hubev_gym/plant/tire.py, lambda_mu scales D only). The paper's s_opt = 0.1 lies past the peak on ice: there
  # Fx is 80 % of its peak and the side force at 1 deg slip angle 22 % of its free-rolling value.
  # The targets are set for the low-mu tire, the condition anti-slip exists for; on high mu a
  # wheel never reaches 0.04 in these scenarios (max 0.005 at 100 km/h).
  slip_target: 0.03               # s_opt
  slip_on: 0.04                   # s_on  (Eq. 57 hysteresis)
  slip_off: 0.02                  # s_off
  kp_nm: 10000.0                  # K_p: 0.01 slip excess removes 100 N m; ~ half of R K_x, the tire's
                                  # torque per unit slip below the peak (R 18 F_z = 1.7-2.7e4 N m)
  kd_nms: 50.0                    # K_d: a slip rising 1 /s removes 50 N m
