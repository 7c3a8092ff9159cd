# Lab 11 (paper, section 4.4): repetitive control against periodic disturbances. On the rig
# sim-paper-ripple (torque ripple 24 and cogging 50 per motor revolution, a load imbalance once
# per revolution, Coulomb friction; no noise) the PI of lab 1 runs at a constant 1 rev/s, so
# the disturbances repeat every second. From 2 s on, the repetitive controller learns the
# torque that cancels them: one internal model per harmonic (orders 1, 24, 50), each learning
# through the inverse of the loop model's response at its frequency.
# The PI alone (repetitive: null) runs right after, the `baseline`.
# and with the plug-in form (one internal model of the whole period, one gain and lead):
#   --set repetitive.type=plug_in --set repetitive.gain=0.02 --set repetitive.lead_samples=2
# (`motionbench analyze` gives its condition max |Q (1 - kr z^lead T_rc)| = 0.99993: it
# converges; with lead_samples=5 it is 1.028 at 208 rad/s and the error grows slowly)
name: repetitive-ripple
description: "Lab 11: repetitive control at 1 rev/s against ripple, cogging and imbalance; periodic velocity error"
rig: sim-paper-ripple
kind: velocity
duration_s: 14.0
reference: {type: ramp, at_s: 0.1, slope_per_s: 12.566370614359172, duration_s: 0.5}   # to 2 pi rad/s
controller:
  type: velocity_pid
  velocity: {kp: 0.04, ki: 0.3}
  velocity_source: {type: drive}
  torque_filter: {type: lowpass1, cutoff_hz: 500.0}
repetitive: {type: harmonic, period_s: 1.0, start_s: 2.0, gain: 0.005, orders: [1, 24, 50]}
baseline: {name: pi_alone, set: {repetitive: null}}   # run right after: no repetitive control
metrics: {from_s: 0.1, to_s: 2.0, settle_band: 0.05}
lesson:
  - {name: periodic_error_before_rad_s, type: periodic_rms, signal: error.velocity_rad_s, period_s: 1.0, from_s: 1.0, to_s: 2.0}
  - {name: periodic_error_after_rad_s, type: periodic_rms, signal: error.velocity_rad_s, period_s: 1.0, from_s: 10.0, to_s: 14.0}
