# Mid-size four-wheel hub-motor EV. Table 1 of the paper plus every value the paper leaves out,
# each with its source or rationale. SI units (rpm only where a motor datasheet speaks rpm).
name: default

chassis:
  mass_kg: 1580.0                 # paper Table 1
  wheelbase_m: 2.67               # paper Table 1 (L)
  cg_to_front_axle_m: 1.04        # paper Table 1 (a)
  cg_to_rear_axle_m: 1.63         # paper Table 1 (b); a + b = L
  track_width_m: 1.565            # paper Table 1 (c)
  cg_height_m: 0.542              # paper Table 1 (h_g)
  wheel_radius_m: 0.313           # paper Table 1 (R); a 205/55 R16 tire rolls at ~0.31 m
  yaw_inertia_kgm2: 2100.0        # paper Table 1 (I_z)
  wheel_inertia_kgm2: 1.2         # tire + rim ~0.9 kg m^2 (205/55 R16) + outer rotor of a direct-drive hub motor ~0.3
  roll_stiffness_front_share: 0.55  # typical passenger car: front anti-roll bar gives ~55 % of roll stiffness (mild understeer)
  load_transfer_time_constant_s: 0.05  # quasi-static roll/pitch with a first-order lag: suspension body modes ~1.5 Hz

resistance:
  drag_coefficient: 0.30          # typical current saloon/hatchback (0.27-0.32)
  frontal_area_m2: 2.2            # mid-size car, ~0.85 x width x height
  air_density_kgpm3: 1.206        # ISO 2533 at 20 degC, sea level
  rolling_resistance_coeff: 0.012 # passenger tire on asphalt (0.010-0.015); also used on ice (hysteresis-dominated)

tire:
  # Magic Formula without shifts; values of the MF 5.2 passenger-car example tire (205/60 R15,
  # Pacejka 2012, "Tire and Vehicle Dynamics", ch. 4 / TNO example), rounded.
  nominal_load_n: 4000.0          # F_z0, MF nominal load of the example tire
  friction_load_sensitivity: -0.08  # p_Dx2 / p_Dy2: peak mu falls ~8 % per +100 % load (MF example -0.06 .. -0.09)
  long_stiffness_per_load: 18.0   # K_x / F_z [1/unit slip]; MF example p_Kx1 ~ 21, radial passenger tires 15-25
  long_shape_c: 1.65              # p_Cx1 (MF example 1.65)
  long_curvature_e: 0.3           # p_Ex1; moderate post-peak fall (sliding/peak ~ 0.6 at full spin)
  lat_stiffness_peak_per_nominal_load: 20.0  # p_Ky1: max cornering stiffness = 20 F_z0 = 80 kN/rad (~1400 N/deg)
  lat_stiffness_load_at_peak_factor: 2.0     # p_Ky2: cornering stiffness peaks at 2 F_z0 (degressive with load)
  lat_shape_c: 1.3                # p_Cy1 (MF example 1.3)
  lat_curvature_e: -0.3           # p_Ey1; peak lateral force at ~6-9 deg slip angle on dry road
  comb_rbx1: 12.35                # r_Bx1 (MF example): G_x,alpha weighting stiffness
  comb_rbx2: 10.77                # |r_Bx2| (MF example)
  comb_rcx1: 1.09                 # r_Cx1 (MF example)
  comb_rby1: 6.46                 # r_By1 (MF example): G_y,kappa weighting stiffness
  comb_rby2: 4.20                 # r_By2 (MF example)
  comb_rcy1: 1.08                 # r_Cy1 (MF example)
  low_speed_eps_mps: 0.1          # epsilon_v of the paper's Eq. 55: slip stays finite at standstill

motor:
  # Direct-drive outer-rotor in-wheel motor of the Protean Pd18 class (public datasheet figures:
  # 1250 Nm peak torque, 80 kW peak power, 1600 rpm maximum speed).
  peak_torque_nm: 1250.0          # T_max,peak of Eq. 10
  max_power_w: 80000.0            # P_max of Eq. 10
  rated_speed_rpm: 611.15         # n_N = 9550 P_max / T_max,peak (continuity of Eq. 10), ~36 km/h at R = 0.313 m
  max_speed_rpm: 1600.0           # n_max, ~189 km/h
  overspeed_taper_rpm: 50.0       # torque falls linearly to zero over the last 50 rpm below n_max (Eq. 10 "zero at n_max")
  torque_time_constant_s: 0.015   # current-loop + inverter torque lag, 10-20 ms (docs/design.md section 4)
  # What a motor commanded below the threshold costs (docs/design.md section 5; hubev_gym/plant/motor.py):
  # ideal-off | induction | pm | spinning. The Pd18 class is a permanent-magnet outer-rotor machine:
  # with the inverter off its magnets still induce stator iron loss, and bearings and windage drag,
  # as a braking torque on the wheel; above the back-EMF limit speed it cannot be switched off.
  # The paper's scenarios run ideal-off, the paper's reading of Eq. 7 (scenario motor_idle_loss).
  idle_loss: pm
  off_torque_threshold_nm: 1.0    # |T_cmd| below this switches the inverter off (where the model allows it)
  back_emf_limit_speed_rpm: 611.15  # pm: no-load back-EMF reaches the bus voltage at n_N: the loss model below
                                    # charges field-weakening current at zero torque from n_N on, i.e. it assumes
                                    # this already (surface-PM hub motors: typically 1.0-1.3 x base speed)
  # Physical loss model that generates the efficiency map (P in W, T in Nm, omega in rad/s):
  copper_loss_w_per_nm2: 0.0075   # P_cu = k T^2: 11.7 kW at peak torque (eta ~ 86 % at peak torque, rated speed)
  iron_loss_w_at_max_speed: 1000.0  # P_fe = P_fe,max (omega / omega_max)^alpha: ~1.2 % of P_max at top speed
  iron_loss_speed_exponent: 1.5   # alpha: hysteresis (~omega) + eddy (~omega^2) blend
  friction_loss_w_per_radps: 0.5  # bearing + seal friction, ~44 W at 100 km/h
  windage_loss_w_per_radps3: 2.0e-5  # ~94 W at top speed
  field_weakening_loss_w: 1200.0  # extra stator copper for the d-axis current: P_fw (1 - omega_N / omega)^2 above n_N
  inverter_idle_loss_w: 80.0      # switching + gate-drive losses whenever the inverter switches
  inverter_loss_w_per_nm: 0.25    # conduction loss ~ phase current ~ |T|: ~310 W at peak torque
  map_torque_points: 51           # grid points over [0, T_max,peak] per quadrant (both quadrants stored)
  map_speed_points: 41            # grid points over [0, omega_max]
  map_file: motor_map_default.npz # stored in hubev_gym/data/, regenerated by `python -m hubev_gym.plant.motor_map`
