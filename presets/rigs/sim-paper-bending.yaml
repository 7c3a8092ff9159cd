# The reference plant of the paper (DESIGN section 5), ideal otherwise, with one strong
# higher bending mode: the "unmodelled dynamics" of the paper's section 4.1. A fifth of
# the motor inertia (the rotor's far end and the coupling hub) swings against the
# encoder's end on a stiff shaft: a pole pair at 1500 rad/s (239 Hz) with damping 0.015,
# about +18 dB in the motor torque -> motor velocity response. Below 500 rad/s the response
# is the two-mass one to 4 %, except that the two-mass resonance moves from 263.0 to
# 262.2 rad/s (runtime/config/bending.py, docs/architecture.md).
#
# What it teaches: model (7) and every design built on it (the loop model, loop shaping,
# state feedback, H-infinity) do not know this mode, and a collocated loop with gain left
# near 1500 rad/s finds it. Lab 2 (high-gain-paradox, kp 0.2) is stable by the model
# (least damped closed-loop mode 0.03) and on sim-paper, but trips here within 0.3 s; even
# at kp 0.12 the mode grows at 1501 rad/s until it trips, with the lab's 500 Hz torque
# low-pass. A 250 Hz torque low-pass (--set controller.torque_filter.cutoff_hz=250) cuts
# the loop gain at the mode and the run goes through: why the high-gain and lowpass-noise
# labs filter the torque command, and why the filters' lag must stay below the rest of
# the loop's (lower the cutoff at kp 0.2 and the loop's own 660 rad/s mode goes unstable).
name: sim-paper-bending
description: Simulated two-mass bench of the paper with a strong higher bending mode at 1500 rad/s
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
  bending_modes:
    # above the two-mass resonance with the fifth split off (288.0 rad/s), below pi/period_s (3141.6)
    - {side: motor, frequency_rad_s: 1500.0, damping_ratio: 0.015, inertia_share: 0.2}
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
