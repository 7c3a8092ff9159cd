"""Demos: playlists of presets that run the bench one experiment after another.

`schema` reads and checks a demo file (presets/demos/NAME.yaml), `plan` is the pure part
(the order of the runs, rests and the duty limit), `runner` drives a Runtime through the
plan, and `headless` runs a demo without a console, with a socket for a second session's
`motionbench estop`.
"""
