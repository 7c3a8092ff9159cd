"""The real-time loop: its own OS process, absolute deadlines, counted overruns.

`process.py` is the entry point of the loop process, `cycle.py` the cycle itself,
`realtime.py` the scheduling set-up and the deadline sleeper, `control.py` the
small shared block through which the server and the loop see each other.
"""
