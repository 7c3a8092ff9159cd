# Lab 12a (paper, section 4.4): PD-type iterative learning control. The same there-and-back
# move is repeated 20 times; between trials the bench rests at the start under feedback. After
# each trial the feedforward torque table learns from the trial's position error taken a few
# cycles ahead (the delay and the lags), filtered by the robustness filter Q. The summary's
# lesson lists the error RMS of every trial (trial 0 is feedback alone).
name: ilc-pd
description: "Lab 12a: PD-type ILC over 20 trials of a repeated move; per-trial error RMS"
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
ilc: {type: pd, trials: 20, trial_s: 0.7, rest_s: 0.3, kp: 1.0, kd: 0.05, lead_samples: 20, q_cutoff_hz: 25.0}
metrics: {from_s: 0.0, to_s: 0.7, settle_band: 0.02}
lesson:
  - {name: trial_error_rms_rad, type: trial_rms}
  - {name: improvement, type: trial_improvement}
