# Open day: the most visual labs on a loop while someone talks at the bench. Each lesson is
# shown with and without its cure. Unattended: on a rig that allows it (the simulated rigs,
# ethercat-virtual) it may play headless; on the real bench it plays from a console.
name: open-day
description: "A loop of the most visual labs: high-gain paradox, notch, input shaper, ILC learning"
repeat: forever
rest_s: 5.0                      # between any two runs [s]
duty:
  moving_s_per_hour: 1800        # the motors move at most half of every hour
unattended: true
steps:
  - preset: high-gain-paradox
    caption: "Lab 2: a high PI gain makes the motor fast, but the load swings on the shaft near 108 rad/s"
    pause_s: 8
  - preset: notch-prefilter
    set: {prefilter: null}
    caption: "Lab 5: a soft loop without a notch: the step leaves the shaft ringing at 272 rad/s"
  - preset: notch-prefilter
    caption: "Lab 5: the notch on the reference cancels the ringing mode: 97 % less residual vibration"
    pause_s: 8
  - preset: shaper-zv
    set: {shaper: null}
    caption: "Lab 6: a point-to-point move without a shaper: the load keeps vibrating after it"
  - preset: shaper-zv
    caption: "Lab 6: a ZV input shaper: two impulses half a period apart cancel the vibration"
    pause_s: 8
  - preset: ilc-pd
    caption: "Lab 12: iterative learning: the same move 20 times, the tracking error falls trial by trial"
    pause_s: 10
