# Lab 1 (paper, section 4.2): collocated PI velocity loop on the motor side at low gains.
# The bench moves as one rigid inertia; the integral action rejects a load-torque step
# from the second motor with zero steady-state error on both sides.
name: collocated-pi
description: "Lab 1: collocated low-gain PI velocity loop; rigid-body behaviour, load-torque step rejected"
rig: sim-paper
kind: velocity
duration_s: 3.0
reference: {type: step, at_s: 0.1, value: 10.0}      # motor velocity [rad/s]
load_torque: {type: step, at_s: 1.5, value: 0.05}   # second motor [N*m]
controller:
  type: velocity_pid
  velocity: {kp: 0.04, ki: 0.3}                     # rigid crossover ~ kp/(Im+Il) = 29 rad/s
  velocity_source: {type: drive}
  torque_filter: {type: lowpass1, cutoff_hz: 500.0}
tunable:
  controller.velocity.kp: {min: 0.0, max: 0.2}
  controller.velocity.ki: {min: 0.0, max: 5.0}
metrics: {from_s: 0.1, to_s: 1.5, settle_band: 0.02}
lesson:
  # zero steady-state error under the load torque: mean error over the last half second
  - {name: motor_steady_error_rad_s, type: mean, signal: reference.velocity_rad_s, minus: motor.velocity_rad_s, from_s: 2.5}
  - {name: load_steady_error_rad_s, type: mean, signal: reference.velocity_rad_s, minus: load.velocity_rad_s, from_s: 2.5}
  - {name: disturbance_peak_error_rad_s, type: peak, signal: reference.velocity_rad_s, minus: motor.velocity_rad_s, from_s: 1.5, to_s: 2.5}
  # rigid body: the two sides move together, the shaft barely vibrates after the step
  - {name: load_motor_difference_rms_rad_s, type: rms, signal: load.velocity_rad_s, minus: motor.velocity_rad_s, from_s: 0.6, to_s: 1.5}
  - {name: flexible_mode_damping, type: closed_loop_damping}
  - {name: flexible_mode_rad_s, type: closed_loop_frequency}
  # compared by lab 3 (non-collocated): the model of this loop, gain swept with ki/kp kept
  - {name: largest_stable_kp, type: largest_stable_gain, kp_max: 2.0}
  - {name: best_flexible_damping, type: best_damping, kp_max: 0.3}
