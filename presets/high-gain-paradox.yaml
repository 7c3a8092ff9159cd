# Lab 2 (paper, section 4.2): the collocated loop of lab 1 pushed to high gains. The motor
# follows faster, but the motor side is now nearly clamped and the load swings on the shaft
# at close to the anti-resonance w_z = sqrt(k/Il) = 119 rad/s: the "high-gain paradox".
name: high-gain-paradox
description: "Lab 2: the collocated PI at high gain; faster motor, the load oscillates near the anti-resonance"
rig: sim-paper
kind: velocity
duration_s: 3.0
reference: {type: step, at_s: 0.1, value: 10.0}
load_torque: {type: step, at_s: 1.5, value: 0.05}
controller:
  type: velocity_pid
  velocity: {kp: 0.2, ki: 1.5}                      # 5x lab 1; the model's stability limit is kp = 0.22
  velocity_source: {type: drive}
  torque_filter: {type: lowpass1, cutoff_hz: 500.0}
tunable:
  controller.velocity.kp: {min: 0.0, max: 0.21}
  controller.velocity.ki: {min: 0.0, max: 5.0}
metrics: {from_s: 0.1, to_s: 1.5, settle_band: 0.02}
lesson:
  # the load swings against the nearly clamped motor after the load-torque step
  - {name: load_oscillation_rad_s, type: natural_frequency, signal: load.velocity_rad_s, minus: motor.velocity_rad_s, from_s: 1.5, to_s: 1.65, above_rad_s: 40.0}
  - {name: load_oscillation_damping, type: decay_damping, signal: load.velocity_rad_s, minus: motor.velocity_rad_s, from_s: 1.5, to_s: 1.65, above_rad_s: 40.0}
  - {name: model_mode_near_antiresonance_rad_s, type: closed_loop_frequency, near_rad_s: 119.0}
  - {name: model_mode_near_antiresonance_damping, type: closed_loop_damping, near_rad_s: 119.0}
  - {name: model_least_damped_mode_rad_s, type: closed_loop_frequency}
  - {name: model_least_damped_mode_damping, type: closed_loop_damping}
  - {name: load_disturbance_peak_rad_s, type: peak, signal: reference.velocity_rad_s, minus: load.velocity_rad_s, from_s: 1.5, to_s: 2.5}
  - {name: motor_disturbance_peak_rad_s, type: peak, signal: reference.velocity_rad_s, minus: motor.velocity_rad_s, from_s: 1.5, to_s: 2.5}
