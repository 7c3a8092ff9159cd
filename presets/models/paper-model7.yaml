# Model (7) of Goubej and Blaha, "Raspberry Pi-based Motion Control Testbed for
# Mechatronics Education": identified motor torque [N*m] -> motor velocity [rad/s].
#   P_m(s) = K/(tau1 s + 1) * (s^2 + 2 xi_z w_z s + w_z^2)/(s^2 + 2 xi_n w_n s + w_n^2)
#            * 1/(tau2 s + 1) * exp(-delay s)
# The physical parameters below (equations (1) plus viscous friction on each side)
# realise the same response, delay aside; presets/rigs/sim-paper.yaml uses them.
name: paper-model7
source: paper, eq. (7)
model_7:
  K: 2047.0
  tau1_s: 0.57
  tau2_s: 0.0012
  xi_z: 0.0099
  w_z_rad_s: 119.0
  xi_n: 0.02
  w_n_rad_s: 263.0
  delay_s: 0.00075
two_mass:
  motor_inertia_kg_m2: 2.7846e-4
  load_inertia_kg_m2: 1.0817e-3
  shaft_stiffness_nm_per_rad: 15.318
  shaft_damping_nm_s_per_rad: 1.462e-3
  motor_viscous_friction_nm_s_per_rad: 1.300e-3
  load_viscous_friction_nm_s_per_rad: 1.087e-3
  current_loop_lag_s: 0.0012
  network_delay_s: 0.00075
