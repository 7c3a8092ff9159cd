"""Reading the runtime's status: tolerant of fields a runtime does or does not carry;
interlocks rendered from whatever list the status holds; the console's tuning check."""

from __future__ import annotations

import math

import pytest

from console.status import Tunable, parse_status
from console.tuning import TuneRefused, check_value
from console.widgets.plots import SignalHistory

LIVE = {"run_time_s": 1.5, "run_duration_s": 3.0, "torque_on": 1.0, "motor_velocity_rad_s": 9.9,
        "motor_position_rad": 1.0, "load_position_rad": 0.9, "load_velocity_rad_s": 9.8, "twist_rad": 0.1}


def test_the_minimal_status_of_a_fresh_runtime() -> None:
    view = parse_status({"state": "idle", "rig": "sim-paper", "loop_alive": True, "live": {}, "log": []})
    assert view.connected and view.state == "idle" and view.preset is None
    assert view.progress == 0.0 and view.interlocks == () and view.first_fault is None


def test_run_progress_signals_and_first_trip() -> None:
    status = {"state": "tripped", "live": LIVE, "signals": {"time_s": 1.5, "reference.velocity_rad_s": 10.0,
                                                             "bus.ok": 1.0},
              "run": {"preset": "velocity-pi", "ended": False,
                      "trips": [{"interlock": "estop", "value": 1.0, "threshold": 0.0, "time_s": 1.25, "cycle": 1250}]}}
    view = parse_status(status)
    assert view.progress == 0.5 and view.tripped and view.torque_on
    assert view.signals["motor.velocity_rad_s"] == 9.9 and view.signals["reference.velocity_rad_s"] == 10.0
    assert view.first_fault == "estop: E-stop pressed at t=1.250 s (cycle 1250)"  # a trip without its text


@pytest.mark.parametrize("interlocks, rows", [
    ([{"name": "overspeed_motor", "state": "ok", "threshold": 345.0},
      {"name": "shaft_twist", "tripped": True, "value": 0.0612}],
     [("overspeed_motor", "ok", "threshold=345"), ("shaft_twist", "TRIPPED", "")]),
    ({"estop": "armed", "following_error": {"enabled": False, "ok": True}},
     [("estop", "armed", ""), ("following_error", "ok", "enabled=False")]),
    ([{"interlock": "ethercat_wkc", "ok": False}], [("ethercat_wkc", "TRIPPED", "")]),
    ("not a list", []),
])
def test_interlocks_are_whatever_the_status_lists(interlocks, rows) -> None:
    view = parse_status({"state": "running", "interlocks": interlocks})
    assert [(i.name, i.state, i.detail) for i in view.interlocks] == rows


def test_an_explicit_first_fault_wins_over_run_trips() -> None:
    status = {"first_fault": {"interlock": "drive_fault", "value": 0x2310, "threshold": 0, "time_s": 0.5, "cycle": 5},
              "run": {"trips": [{"interlock": "estop", "time_s": 1.0, "cycle": 9}]}}
    assert parse_status(status).first_fault.startswith("drive_fault: 8976 beyond 0")


def test_tunables_and_recording() -> None:
    status = {"tunable": {"controller.velocity.kp": {"min": 0.0, "max": 0.2, "value": 0.05}, "broken": 3},
              "recording": {"save": "/tmp/a.rrd", "viewer_url": "rerun+http://127.0.0.1:9876/proxy"}}
    view = parse_status(status)
    assert view.tunables == (Tunable("controller.velocity.kp", 0.05, 0.0, 0.2),)
    assert view.save == "/tmp/a.rrd" and view.viewer_url.endswith("/proxy")


KP = Tunable("controller.velocity.kp", 0.04, 0.0, 0.2)


@pytest.mark.parametrize("text, value", [("0.06", 0.06), (" 0.2 ", 0.2), ("0", 0.0), ("1e-2", 0.01)])
def test_tuning_within_bounds_passes(text: str, value: float) -> None:
    assert check_value(text, KP) == value


@pytest.mark.parametrize("text, words", [
    ("0.2000001", "allowed [0, 0.2]"), ("-0.01", "allowed [0, 0.2]"), ("nan", "not a finite number"),
    ("inf", "not a finite number"), ("", "is not a number"), ("0,05", "is not a number"),
])
def test_tuning_out_of_bounds_or_non_finite_is_refused(text: str, words: str) -> None:
    with pytest.raises(TuneRefused, match=words.replace("[", r"\[").replace("]", r"\]")):
        check_value(text, KP)


def test_history_keeps_one_column_per_new_run_time_and_restarts_with_a_run() -> None:
    history = SignalHistory(samples=3)
    for t in (0.1, 0.1, 0.2, 0.3, 0.4):
        history.add({"time_s": t, "x": t * 10})
    assert history.of("x") == [(2.0, 2.0), (3.0, 3.0), (4.0, 4.0)]
    assert history.add({"time_s": 0.05, "x": -1.0})  # time went back: a new run
    assert history.of("x") == [(-1.0, -1.0)] and not math.isnan(history.of("x")[0][0])


def test_band_chart_one_column_per_sample_newest_right_over_the_rows_given() -> None:
    from console.widgets.plots import band_chart

    lines = band_chart([(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)], 5, 2)
    assert len(lines) == 2 and all(len(line) == 5 for line in lines)
    assert lines == ["   ▁█", "  ▁  "]  # a line: the top of its block is the value, 16 levels over two rows
    assert band_chart([(3.0, 3.0)] * 10, 4, 2) == ["    ", "▁▁▁▁"]  # flat: one level, last 4 columns
    assert band_chart([], 3, 2) == ["   ", "   "]
    assert band_chart([(0.0, 0.0), (0.0, 8.0)], 2, 4, ascii_only=True) == [" #", " #", " #", ".#"]


def test_the_console_refuses_a_position_gain_the_loop_cannot_realise() -> None:
    # 2 / period_s = 2000 1/s at 1 kHz (runtime.config.sampling_rules); the bounds here are wider
    view = parse_status({"period_s": 0.001, "tunable": {"controller.position.kp": {"min": 0.0, "max": 1e4,
                                                                                    "value": 15.0}}})
    assert view.period_s == 0.001
    (kp,) = view.tunables
    assert check_value("1999.9", kp, view.period_s) == 1999.9
    with pytest.raises(TuneRefused, match=r"controller.position.kp=2000.0 refused: .*allowed: below 2000 1/s"):
        check_value("2000", kp, view.period_s)
    assert check_value("2000", kp, None) == 2000.0  # a runtime that gives no period: the bounds alone
    assert parse_status({}).period_s is None
