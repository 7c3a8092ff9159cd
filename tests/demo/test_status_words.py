"""`motionbench status` after a trip, as a student reconnecting reads it: the trip in the
runtime's words, and that the latch holds until `motionbench reset`."""

from __future__ import annotations

from runtime.shell import format_status

HEARTBEAT_TRIP = {"interlock": "console_heartbeat", "value": 0.5007, "threshold": 0.5, "time_s": 5.881, "cycle": 5881,
                  "text": "console_heartbeat: operator link silent for 0.50 s (limit 0.50 s) at t=5.881 s (cycle 5881)"}


def test_a_trip_is_told_in_words_with_what_clears_it() -> None:
    status = {"state": "tripped", "rig": "sim-paper", "loop_alive": True, "live": {"run_time_s": 6.07},
              "run": {"preset": "velocity-pi", "ended": True, "save": "/r/velocity-pi.rrd", "trips": [HEARTBEAT_TRIP]}}
    lines = format_status(status).splitlines()
    assert lines[0] == "state tripped on rig sim-paper"
    assert lines[1] == "run velocity-pi: ended, t = 6.07 s, recording /r/velocity-pi.rrd"
    assert lines[2] == "  trip " + HEARTBEAT_TRIP["text"]
    assert "motionbench reset" in lines[3]
    at_rest = format_status({**status, "state": "idle"})
    assert "motionbench reset" not in at_rest  # nothing latched: nothing to reset
