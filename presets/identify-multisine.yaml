# Identification with a low-crest-factor multisine (paper section 4.1, Fig. 4): the motor
# turns at 20 rad/s under a low-gain PI velocity loop (the plant has a free integrator and
# Coulomb friction is then a constant), the multisine torque is added to the motor's.
# After the run the server estimates the FRF (joint input-output method, unbiased in
# closed loop), fits model (7) and the physical two-mass model, and writes the model file
# and the figure next to --summary (or --save). Six random-phase realisations make the
# stated uncertainty hold ripple, cogging and friction, not only noise (issue 14).
# Nothing here is specific to the simulator.
name: identify-multisine
description: Multisine identification in a low-gain velocity loop; FRF, model (7) and two-mass fit
rig: sim-paper-real
kind: identify
duration_s: 50.5                 # start_s + realisations x (transient_periods + periods) x period_s
reference:                       # operating point: motor velocity [rad/s]
  type: ramp
  slope_per_s: 40.0
  duration_s: 0.5
controller:
  type: velocity_pid
  velocity:
    kp: 0.01                     # N*m*s/rad: crossover ~ kp/(Im+Il) = 7 rad/s, below the band's modes
    ki: 0.05
  velocity_source: {type: drive}
excitation:
  signal: multisine
  amplitude_nm: 0.1              # peak
  f_min_hz: 0.244140625          # 1 / period: every bin up to f_max_hz
  f_max_hz: 200.0
  period_s: 4.096
  periods: 1                     # per realisation
  transient_periods: 1
  realisations: 6                # random phases: the spread over them holds the nonlinear distortion
  start_s: 1.0
  input: motor
  loop: closed
  phases: low_crest
safety:
  torque_limit_nm: 0.3
metrics:                         # judge the ramp to the operating point, before the excitation
  from_s: 0.0
  to_s: 1.0
