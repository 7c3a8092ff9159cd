# The paper bench with the periodic disturbances of a real one and nothing random: torque
# ripple and cogging (periodic in motor angle), a load imbalance (periodic in load angle),
# Coulomb friction and torque saturation; no noise, no quantization (repetitive-ripple).
name: sim-paper-ripple
description: Simulated two-mass bench of the paper with the periodic disturbances only (ripple, cogging, imbalance) and friction
backend: sim
period_s: 0.001
plant:
  motor_inertia_kg_m2: 2.7846e-4
  load_inertia_kg_m2: 1.0817e-3
  shaft_stiffness_nm_per_rad: 15.318
  shaft_damping_nm_s_per_rad: 1.462e-3
  motor_viscous_friction_nm_s_per_rad: 1.300e-3
  load_viscous_friction_nm_s_per_rad: 1.087e-3
  current_loop_lag_s: 0.0012
  network_delay_s: 0.00075
  flywheels_kg_m2:
    small: 5.0e-4
    large: 2.0e-3
  flywheel: null
sim:
  torque_saturation: true
  coulomb_friction: {motor_nm: 0.004, load_nm: 0.003}  # sticks below these
  torque_ripple:                 # commutation ripple, 6 per electrical period (4 pole pairs)
    - {order: 24, amplitude_nm: 0.002}
  cogging:
    - {order: 50, amplitude_nm: 0.001, phase_rad: 0.3}
  load_imbalance: {amplitude_nm: 0.004}
  encoder_quantization: false
  encoder_counts_per_rev: 20000
  noise: null
  seed: 1
limits:
  torque_limit_nm: 0.5
  torque_saturation_trip_s: 0.5
  overspeed_rad_s: 345.0
  twist_limit_rad: 0.05
  standstill_rad_s: 1.0
  safe_stop_decel_rad_s2: 300.0
  safe_stop_timeout_s: 2.0
  safe_stop_gain_nm_s_per_rad: 0.02
  heartbeat_timeout_s: 0.5
  # the simulator advances only when the loop writes, so a stalled loop cannot move the
  # simulated bench: lenient loop-timing limits keep runs on a busy machine going (a shared
  # 2-core machine was seen to hold a SCHED_FIFO loop for 0.43 s). Real rigs keep the strict
  # defaults (stall 0.05 s, 10 overruns in a row; docs/safety.md).
  stall_trip_s: 1.0
  overrun_trip_count: 50
on_console_loss: safe_stop
allow_unattended: true  # demos may play headless, with no operator: nothing real moves
