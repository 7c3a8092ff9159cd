# Cascade position/velocity control on the motor side: a P position loop over a PI
# velocity loop, with velocity feedforward from a jerk-limited point-to-point move of
# one revolution (paper, Fig. 5).
name: position-cascade
description: Cascade P position / PI velocity loop; one-revolution S-curve move and back
rig: sim-paper
kind: position
duration_s: 3.0
reference:                       # motor position reference [rad]
  type: sequence
  items:
    - {type: scurve, at_s: 0.1, distance: 6.283185307179586, max_rate: 30.0, max_accel: 200.0, max_jerk: 20000.0}
    - {type: scurve, at_s: 1.6, distance: -6.283185307179586, max_rate: 30.0, max_accel: 200.0, max_jerk: 20000.0}
controller:
  type: cascade
  position:
    kp: 15.0                     # 1/s
    velocity_feedforward: 1.0
    accel_feedforward: 1.0
  velocity:
    kp: 0.04
    ki: 0.3
  velocity_source: {type: encoder, cutoff_hz: 300.0}
  torque_filter: {type: lowpass1, cutoff_hz: 500.0}
tunable:
  controller.position.kp: {min: 0.0, max: 60.0}
  controller.velocity.kp: {min: 0.0, max: 0.2}
  controller.velocity.ki: {min: 0.0, max: 5.0}
metrics:                         # judge the first move
  from_s: 0.1
  to_s: 1.6
  settle_band: 0.02
