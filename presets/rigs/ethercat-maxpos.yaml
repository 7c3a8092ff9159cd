# The real bench (DESIGN section 1): two Maxon MAXPOS 50/5 on EtherCAT in CST mode, each
# driving a Nanotec DB43M024030 (rated 0.17 N*m, 20000 counts/rev), on the Raspberry Pi's
# eth0. Bring it up after checking it with ethercat-virtual.yaml (docs/hardware.md).
# The plant section is the identified model of the paper: presets use it for feedforward
# and it documents the bench; the drives, not the simulator, make the motion here.
name: ethercat-maxpos
description: Two Maxon MAXPOS 50/5 drives in CST mode on eth0, the paper's bench, 1 kHz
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
  network_delay_s: 0.00075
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
on_console_loss: safe_stop
allow_unattended: false  # the real bench: demos play from a console, where the operator is watched
ethercat:
  interface: eth0
  vendor_id: 0x000000FB          # Maxon Motor AG
  motor:
    position: 1
    # The MAXPOS 50/5 product code was not verified here (no ESI file at hand): take it from
    # the ESI, or from the refusal message of the first bring-up, which names what it found.
    product_code: 0x00000000
    encoder_counts_per_rev: 20000   # 5000-line encoder, quadrature
    rated_torque_nm: 0.17           # 0x6076 must hold the same value (mN*m) in the drive
    velocity_rad_s_per_unit: 0.10471975511965977   # 0x606C in rpm (the drive's default 0x60A9)
  load:
    position: 2
    product_code: 0x00000000
    encoder_counts_per_rev: 20000
    rated_torque_nm: 0.17
    velocity_rad_s_per_unit: 0.10471975511965977
  complete_access: auto
  sm_watchdog_ms: 100.0
  distributed_clocks: false        # set true to run SYNC0 at the loop period
  wkc_trip_misses: 3
  state_check_every: 100
  receive_timeout_us: 500
