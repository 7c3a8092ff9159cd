# Lab 12b (paper, section 4.4): model-based iterative learning control in the frequency
# domain. The same repeated move as lab 12a; after each trial the correction grows by the
# trial's error spectrum divided by the loop's reference response T (from the rig's model,
# or a model file: ilc.model), cut off by the robustness filter Q. With an exact model the
# first learning step already removes most of the error; compare the curve with lab 12a's.
name: ilc-model
description: "Lab 12b: model-based (frequency-domain) ILC over 20 trials of a repeated move; per-trial error RMS"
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
ilc: {type: model, trials: 20, trial_s: 0.7, rest_s: 0.3, alpha: 1.0, q_cutoff_hz: 25.0}   # inverts T of the loop model
metrics: {from_s: 0.0, to_s: 0.7, settle_band: 0.02}
lesson:
  - {name: trial_error_rms_rad, type: trial_rms}
  - {name: improvement, type: trial_improvement}
