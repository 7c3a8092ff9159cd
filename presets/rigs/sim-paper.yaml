# The reference plant of the paper (DESIGN section 5) at a 1 kHz loop, ideal variant:
# every non-ideality is off. Switch them on under `sim:` (see sim-paper-real.yaml).
name: sim-paper
description: Simulated two-mass bench of the paper, ideal, 1 kHz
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
  # exchangeable flywheels on the load side, added to the load inertia (eq. (4): r = sqrt(1 + Il/Im))
  flywheels_kg_m2:
    small: 5.0e-4
    large: 2.0e-3
  flywheel: null
limits:
  torque_limit_nm: 0.5          # drive peak torque (rated torque is 0.17 N*m)
  torque_saturation_trip_s: 0.5
  overspeed_rad_s: 345.0        # 110 % of rated 3000 rpm
  twist_limit_rad: 0.05         # k * 0.05 rad = 0.77 N*m in the shaft
  standstill_rad_s: 1.0
  safe_stop_decel_rad_s2: 300.0    # both motors brake: 2 * 0.5 N*m / (Im + Il) = 735 rad/s^2 at most
  safe_stop_timeout_s: 2.0
  safe_stop_gain_nm_s_per_rad: 0.02 # velocity P gain of each motor while braking
  heartbeat_timeout_s: 0.5
  # the simulator advances only when the loop writes, so a stalled loop cannot move the
  # simulated bench: lenient loop-timing limits keep runs on a busy machine going (a shared
  # 2-core machine was seen to hold a SCHED_FIFO loop for 0.43 s). Real rigs keep the strict
  # defaults (stall 0.05 s, 10 overruns in a row; docs/safety.md).
  stall_trip_s: 1.0
  overrun_trip_count: 50
on_console_loss: safe_stop
allow_unattended: true  # demos may play headless, with no operator: nothing real moves
