# The paper's bench (plant as sim-paper.yaml) behind two virtual MAXPOS-like drives on a
# veth pair: the real pysoem master path, without hardware. The backend creates the pair
# mbm0 (master) / mbv0 (drives) and starts `motionbench virtual-drives` when none answer.
name: ethercat-virtual
description: Two virtual CST drives on a veth pair, the paper's two-mass plant, 1 kHz
backend: ethercat
period_s: 0.001
plant:
  motor_inertia_kg_m2: 2.7846e-4
  load_inertia_kg_m2: 1.0817e-3
  shaft_stiffness_nm_per_rad: 15.318
  shaft_damping_nm_s_per_rad: 1.462e-3
  motor_viscous_friction_nm_s_per_rad: 1.300e-3
  load_viscous_friction_nm_s_per_rad: 1.087e-3
  current_loop_lag_s: 0.0012
  network_delay_s: 0.00075      # command-to-torque dead time, bus included (see docs/hardware.md)
  flywheels_kg_m2:
    small: 5.0e-4
    large: 2.0e-3
  flywheel: null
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
  # the virtual plant advances one period per process-data frame (runtime/virtual/line.py),
  # so a stalled loop cannot move it, as on the simulator: the same lenient loop-timing
  # limits keep runs on a busy shared machine going (below the 1 s SM watchdog, so that the
  # master names a stall first). ethercat-maxpos.yaml keeps the strict defaults (stall
  # 0.05 s, 10 overruns in a row; docs/safety.md).
  stall_trip_s: 0.5
  overrun_trip_count: 50
on_console_loss: safe_stop
allow_unattended: true  # demos may play headless, with no operator: nothing real moves
ethercat:
  interface: mbm0
  vendor_id: 0x000000FB
  motor:
    position: 1
    product_code: 0x61500000    # the virtual drives report the rig's codes
    encoder_counts_per_rev: 20000
    rated_torque_nm: 0.17
    velocity_rad_s_per_unit: 1.0471975511965976e-4   # 0.001 rpm
  load:
    position: 2
    product_code: 0x61500000
    encoder_counts_per_rev: 20000
    rated_torque_nm: 0.17
    velocity_rad_s_per_unit: 1.0471975511965976e-4
  complete_access: auto
  sm_watchdog_ms: 1000.0          # 1 s: shared CI machines stall processes for 100 ms at times (real bench: 100)
  distributed_clocks: false
  wkc_trip_misses: 3
  state_check_every: 100
  receive_timeout_us: 5000      # the virtual drives share the CPU: wait for a late answer (docs/hardware.md)
  virtual:
    drives_ifname: mbv0
    start: true
    complete_access: true
