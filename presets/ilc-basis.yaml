# Lab 12d (paper, section 4.4): basis-function iterative learning control. The correction
# is a sum of 50 Gaussian bumps spread over the trial (ilc.basis_count); only their 50
# weights are learnt, by the same norm-optimal step projected on the basis. Fewer
# parameters learn from noise less and cost less, but the error floor is what the basis
# can express: try --set ilc.basis_count=15 and =150.
name: ilc-basis
description: "Lab 12d: basis-function ILC over 20 trials of a repeated move; per-trial error RMS"
rig: sim-paper
kind: position
duration_s: 20.0
reference:                       # motor position [rad], from the start of each trial
  type: sequence
  items:
    - {type: scurve, at_s: 0.05, distance: 1.0, max_rate: 10.0, max_accel: 100.0, max_jerk: 5000.0}
    - {type: scurve, at_s: 0.35, distance: -1.0, max_rate: 10.0, max_accel: 100.0, max_jerk: 5000.0}
controller:
  type: cascade
  position: {kp: 15.0, velocity_feedforward: 0.0, accel_feedforward: 0.0}   # feedback alone
  velocity: {kp: 0.04, ki: 0.3}
  velocity_source: {type: drive}
  torque_filter: {type: lowpass1, cutoff_hz: 500.0}
ilc: {type: basis, trials: 20, trial_s: 0.7, rest_s: 0.3, basis_count: 50, weight: 0.01}
metrics: {from_s: 0.0, to_s: 0.7, settle_band: 0.02}
lesson:
  - {name: trial_error_rms_rad, type: trial_rms}
  - {name: improvement, type: trial_improvement}
