# 2x2 identification, eq. (6): both motors excited by the same multisine, the load motor's
# with the sign inverted in the second block ([[1, 1], [1, -1]]), so that the FRF matrix
# from both torques to both velocities follows per frequency as S_yr S_ur^-1. The motor
# keeps its low-gain PI velocity loop at 20 rad/s; the load motor has no controller.
name: identify-mimo
description: 2x2 identification with both motors (eq. 6); FRF matrix and two-mass fit
rig: sim-paper-real
kind: identify
duration_s: 59.0
reference:                       # operating point: motor velocity [rad/s]
  type: ramp
  slope_per_s: 40.0
  duration_s: 0.5
controller:
  type: velocity_pid
  velocity:
    kp: 0.01
    ki: 0.05
  velocity_source: {type: drive}
excitation:
  signal: multisine
  amplitude_nm: 0.06             # peak, on each motor
  f_min_hz: 0.244140625
  f_max_hz: 200.0
  period_s: 4.096
  periods: 6
  transient_periods: 1
  start_s: 1.0
  input: both
  loop: closed
  phases: low_crest
safety:
  torque_limit_nm: 0.3
metrics:                         # judge the ramp to the operating point, before the excitation
  from_s: 0.0
  to_s: 1.0
