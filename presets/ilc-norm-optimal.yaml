# Lab 12c (paper, section 4.4): norm-optimal iterative learning control. The trial is one
# vector: the loop model's impulse response makes the lifted matrix G, and after each trial
# the correction changes by (G'G + w I)^-1 G' e, the change that minimises the next trial's
# error plus w times the change itself (ilc.weight, relative to G'G). It needs no
# robustness filter: a larger weight learns more slowly and more cautiously. Try
# --set ilc.weight=0.001 (faster, but watch a trial's error jump where the model is off).
name: ilc-norm-optimal
description: "Lab 12c: norm-optimal (lifted) ILC over 20 trials of a repeated move; per-trial error RMS"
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
ilc: {type: norm_optimal, trials: 20, trial_s: 0.7, rest_s: 0.3, weight: 0.01}   # lifted G of the loop model
metrics: {from_s: 0.0, to_s: 0.7, settle_band: 0.02}
lesson:
  - {name: trial_error_rms_rad, type: trial_rms}
  - {name: improvement, type: trial_improvement}
