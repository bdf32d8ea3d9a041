# The paper's vehicle (Hong et al. 2023, Sec. 3.1); schema: bench/vehicle.py (VehicleParams).
# SI units; the FMU's defaults (modelDescription.xml start values) match these numbers.
mass_kg: 1.789            # m, Sec. 3.1.1
arm_length_m: 0.225       # r (frame radius), Sec. 3.1.1
ixx_kg_m2: 23.5e-3        # I_xx, simple pendulum fit, Sec. 3.1.2 / Fig. 11
iyy_kg_m2: 23.5e-3        # I_yy = I_xx by symmetry (Sec. 3.1.2)
izz_kg_m2: 36.2e-3        # I_zz, bifilar pendulum fit, Fig. 12
thrust_gain_n: 9.134      # b_T per motor per M_cmd: dynamic fit, eq. (26) (static fit 8.8381)
drag_gain_nm: 0.13        # b_d per motor per M_cmd, eq. (27) (static fit 0.12973)
motor_cutoff_rad_s: 15.36 # omega_m, eq. (26)
speed_gain_rad_s: 756.6   # b_omega, eq. (7) / Fig. 14
thrust_coeff: 14.769e-6   # K_T, eq. (5) / Fig. 15
drag_coeff: 2.1758e-7     # K_d, eq. (6) / Fig. 17
gravity_m_s2: 9.81
delay_s:                  # Sec. 3.1.5; pitch = roll by symmetry (not measured in the paper)
  roll: 0.06
  pitch: 0.06
  yaw: 0.06
  altitude: 0.0
