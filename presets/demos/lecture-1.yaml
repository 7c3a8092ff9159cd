# Lecture 1: the first three labs in order (docs/course.md), each with what to look at. A
# lecturer plays it from the console (`motionbench demo lecture-1`), pausing (space) to talk.
name: lecture-1
description: "Labs 1-3 in order: collocated PI, the high-gain paradox, non-collocated feedback"
repeat: 1
rest_s: 3.0
unattended: false                # a lecturer is at the console
steps:
  - preset: collocated-pi
    caption: "Lab 1: a low-gain PI on the motor; motor and load move as one rigid body, the load-torque step is rejected"
    pause_s: 10
  - preset: high-gain-paradox
    caption: "Lab 2: the same loop at high gain; the motor is faster, the load oscillates near the anti-resonance (108 rad/s)"
    pause_s: 10
  - preset: non-collocated
    caption: "Lab 3: the PI on the load velocity; the largest stable gain is twelve times smaller, the step rings"
