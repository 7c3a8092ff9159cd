# Identification with a PRBS (maximum-length sequence, 2047 bits held 2 cycles each) added
# to the motor torque in a low-gain PI velocity loop at 20 rad/s (paper section 4.1).
# The FRF, model (7) and two-mass fits, model file and figure are made as for the multisine.
name: identify-prbs
description: PRBS identification in a low-gain velocity loop; FRF, model (7) and two-mass fit
rig: sim-paper-real
kind: identify
duration_s: 30.0
reference:                       # operating point: motor velocity [rad/s]
  type: ramp
  slope_per_s: 40.0
  duration_s: 0.5
controller:
  type: velocity_pid
  velocity:
    kp: 0.01                     # N*m*s/rad: crossover ~ 7 rad/s
    ki: 0.05
  velocity_source: {type: drive}
excitation:
  signal: prbs
  amplitude_nm: 0.05             # +-, crest factor 1
  prbs_order: 11                 # 2047 bits
  prbs_divider: 2                # bit rate 500 Hz: the spectrum's first zero at 500 Hz
  f_min_hz: 0.2
  f_max_hz: 200.0                # bins of the FRF and the fit
  periods: 6
  transient_periods: 1
  start_s: 1.0
  input: motor
  loop: closed
safety:
  torque_limit_nm: 0.3
metrics:                         # judge the ramp to the operating point, before the excitation
  from_s: 0.0
  to_s: 1.0
