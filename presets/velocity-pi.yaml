# Collocated PI velocity loop on the motor side at low gains: the bench behaves as one
# rigid inertia. A velocity step, then a load-torque step from the second motor that
# the integral action rejects (paper, section 4.2).
name: velocity-pi
description: Collocated PI velocity loop; a velocity step, then a load-torque step from the second motor
rig: sim-paper
kind: velocity
duration_s: 3.0
reference:                       # motor velocity reference [rad/s]
  type: step
  at_s: 0.1
  value: 10.0
load_torque:                     # second motor's torque [N*m], a disturbance on the load
  type: step
  at_s: 1.5
  value: 0.05
controller:
  type: velocity_pid
  velocity:
    kp: 0.04                     # N*m*s/rad: rigid crossover ~ kp/(Im+Il) = 29 rad/s
    ki: 0.3                      # N*m/rad
  velocity_source: {type: drive}
  torque_filter: {type: lowpass1, cutoff_hz: 500.0}
tunable:
  controller.velocity.kp: {min: 0.0, max: 0.2}
  controller.velocity.ki: {min: 0.0, max: 5.0}
metrics:                         # judge the velocity step before the disturbance arrives
  from_s: 0.1
  to_s: 1.5
  settle_band: 0.02
