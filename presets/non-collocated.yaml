# Lab 3 (paper, section 4.2): the same PI loop fed back from the load-side velocity
# (non-collocated). The sensor now sits behind the shaft: the phase of the flexible mode
# turns against the loop, the stable gains are about ten times smaller than in lab 1, and no
# gain adds damping to the flexible mode.
name: non-collocated
description: "Lab 3: PI velocity loop on the load-side velocity; largest stable gain and damping vs lab 1"
rig: sim-paper
kind: velocity
duration_s: 3.0
reference: {type: step, at_s: 0.1, value: 10.0}
load_torque: {type: step, at_s: 1.5, value: 0.05}
controller:
  type: velocity_pid
  velocity: {kp: 0.008, ki: 0.06}                   # the same ki/kp as lab 1, below the limit
  velocity_source: {type: drive}
  torque_filter: {type: lowpass1, cutoff_hz: 500.0}
  feedback_side: load
tunable:
  controller.velocity.kp: {min: 0.0, max: 0.017}
  controller.velocity.ki: {min: 0.0, max: 0.5}
metrics: {from_s: 0.1, to_s: 1.5, settle_band: 0.02}
lesson:
  - {name: largest_stable_kp, type: largest_stable_gain, kp_max: 2.0}
  - {name: best_flexible_damping, type: best_damping, kp_max: 0.03}
  - {name: flexible_mode_damping, type: closed_loop_damping}
  - {name: load_vibration_rms_rad_s, type: vibration_rms, signal: load.velocity_rad_s, minus: motor.velocity_rad_s, from_s: 0.6, to_s: 1.5}
  - {name: load_steady_error_rad_s, type: mean, signal: reference.velocity_rad_s, minus: load.velocity_rad_s, from_s: 2.5}
