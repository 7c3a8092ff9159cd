# Lab 13 (paper, section 3, eq. (4)): the resonance ratio r = sqrt(1 + Il/Im). The same
# recipe (collocated PI, ki/kp as in lab 1, the highest gain that keeps every closed-loop
# mode damped to at least 0.25) is applied to load inertias from r = 1.3 to r = 4 on the loop
# model; the lesson table gives per r the best damping any gain reaches, the recipe's gain
# and the load-velocity bandwidth. Low r cannot be damped enough, high r is sluggish: the
# optimum lies near r = 2. The run itself is the bench as mounted (r = 2.21); mount another
# flywheel on the rig (plant.flywheel: small, r = 2.62, or large, r = 3.49) to see a variant.
name: resonance-ratio
description: "Lab 13: the same PI recipe on flywheel variants r = 1.3 .. 4; damping and bandwidth per variant"
rig: sim-paper
kind: velocity
duration_s: 2.0
reference: {type: step, at_s: 0.1, value: 10.0}
load_torque: {type: step, at_s: 1.2, value: 0.05}
controller:
  type: velocity_pid
  velocity: {kp: 0.04, ki: 0.3}
  velocity_source: {type: drive}
  torque_filter: {type: lowpass1, cutoff_hz: 500.0}
metrics: {from_s: 0.1, to_s: 1.2, settle_band: 0.02}
lesson:
  - {name: variants, type: resonance_ratio_table, target_damping: 0.25, kp_max: 0.3}
  - {name: optimum_r, type: resonance_ratio_optimum, target_damping: 0.25, kp_max: 0.3}
  - {name: mounted_flexible_damping, type: closed_loop_damping}
