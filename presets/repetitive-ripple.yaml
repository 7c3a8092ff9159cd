# Lab 11 (paper, section 4.4): repetitive control against periodic disturbances. On the real
# bench's simulator (sim-paper-real: torque ripple 24 and cogging 50 per motor revolution,
# a load imbalance once per revolution, friction, quantization, noise) the PI of lab 1 runs
# at a constant 1 rev/s; the disturbances then repeat every second. From 2 s on, the plug-in
# repetitive controller learns the torque that cancels them, period after period.
# Compare with the PI alone:  --set repetitive=null
name: repetitive-ripple
description: "Lab 11: plug-in repetitive control at 1 rev/s against ripple, cogging and imbalance; periodic velocity error"
rig: sim-paper-real
kind: velocity
duration_s: 14.0
reference: {type: ramp, at_s: 0.1, slope_per_s: 12.566370614359172, duration_s: 0.5}   # to 2 pi rad/s
controller:
  type: velocity_pid
  velocity: {kp: 0.04, ki: 0.3}
  velocity_source: {type: drive}
  torque_filter: {type: lowpass1, cutoff_hz: 500.0}
repetitive: {type: plug_in, period_s: 1.0, start_s: 2.0, gain: 0.02, lead_samples: 5}
metrics: {from_s: 0.1, to_s: 2.0, settle_band: 0.05}
lesson:
  - {name: periodic_error_before_rad_s, type: periodic_rms, signal: error.velocity_rad_s, period_s: 1.0, from_s: 1.0, to_s: 2.0}
  - {name: periodic_error_after_rad_s, type: periodic_rms, signal: error.velocity_rad_s, period_s: 1.0, from_s: 10.0, to_s: 14.0}
