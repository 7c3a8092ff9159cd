"""The run's result on the Run screen (issue 13.4): finished or tripped, step metrics,
the lesson's numbers, the recording and the command that opens it."""

from __future__ import annotations

from console.app import ConsoleApp
from console.messages import StatusUpdate
from console.views.result import result_lines
from console.status import parse_status

RESULT = {"tripped": False, "duration_s": 3.0, "cycles": 3000, "trips": [],
          "metrics": {"motor": {"rise_time_s": 0.0123, "overshoot_pct": 4.2, "settling_time_s": 0.2, "rms_error": 0.5}},
          "lesson": {"motor_steady_error_rad_s": 0.00123, "flexible_mode_damping": 0.031},
          "recording": "/data/collocated-pi.rrd"}


def ended(result: dict | None, ended: bool = True) -> dict:
    return {"state": "idle", "run": {"preset": "collocated-pi", "ended": ended, "result": result}}


def test_a_finished_run_shows_metrics_lesson_and_recording() -> None:
    lines = result_lines(parse_status(ended(RESULT)))
    assert lines[0] == "FINISHED collocated-pi: 3 s, 3000 cycles"
    assert any("rise 0.0123 s" in line and "overshoot 4.2 %" in line for line in lines)
    assert "  lesson motor_steady_error_rad_s: 0.00123 rad/s" in lines
    assert "  lesson flexible_mode_damping: 0.031" in lines
    assert lines[-1] == "  recording /data/collocated-pi.rrd  (open it: rerun /data/collocated-pi.rrd)"


def test_the_overrides_a_run_was_started_with_are_shown() -> None:
    lines = result_lines(parse_status(ended({**RESULT, "overrides": {"duration_s": 20, "prefilter": None}})))
    assert lines[1] == "  set prefilter=null"  # the baseline of lab 5, told from the run with its notch
    only_duration = ended({**RESULT, "overrides": {"duration_s": 20}})  # on the state line already
    assert not any(line.startswith("  set") for line in result_lines(parse_status(only_duration)))


def test_a_tripped_run_says_so_and_a_running_one_shows_nothing() -> None:
    trip = {"interlock": "estop", "text": "estop: 1 beyond 0 at t=1.000 s (cycle 1000)"}
    lines = result_lines(parse_status(ended({**RESULT, "tripped": True, "trips": [trip]})))
    assert lines[0].startswith("TRIPPED collocated-pi after 3 s: estop")
    assert result_lines(parse_status(ended(None, ended=False))) == []
    assert result_lines(parse_status(ended({"computing": True})))[0].endswith("computing its result...")


IDENTIFIED = {"periods": 6, "model_7": {"K": {"value": 2046.3, "std": 4e-07}, "w_z_rad_s": {"value": 119.0, "std": 6e-10},
                                       "w_n_rad_s": {"value": 263.0, "std": 1e-10}, "xi_n": {"value": 0.02, "std": 5e-13}},
              "model_file": "/data/identify-prbs.model.yaml", "figure": "/data/identify-prbs.fig4.png"}
"""A status' run.identification as runtime/ident/report.py writes it (abridged)."""


def test_an_identification_says_what_it_found_and_where_it_wrote_the_model() -> None:
    status = ended({**RESULT, "lesson": {}, "recording": "/data/identify-prbs.rrd"})
    assert result_lines(parse_status(status))[-1].startswith("  recording")  # the run alone: nothing to say
    status["run"]["identification_pending"] = True
    assert "  identifying: FRF and model fits, written next to the recording..." in result_lines(parse_status(status))
    del status["run"]["identification_pending"]
    status["run"]["identification"] = IDENTIFIED
    lines = result_lines(parse_status(status))
    assert "  model (7): w_n_rad_s 263, w_z_rad_s 119, xi_n 0.02" in lines
    assert "  model file /data/identify-prbs.model.yaml" in lines and "  figure /data/identify-prbs.fig4.png" in lines
    status["run"]["identification"] = {"error": "the run tripped; nothing identified"}
    assert "  identification FAILED: the run tripped; nothing identified" in result_lines(parse_status(status))


async def test_the_run_screen_shows_the_result_when_the_run_ends() -> None:
    app = ConsoleApp("/nonexistent.sock", link=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("2")
        panel = app.query_one("#run-result")
        app.post_message(StatusUpdate(parse_status(ended(None, ended=False))))
        await pilot.pause()
        assert not panel.display
        app.post_message(StatusUpdate(parse_status(ended(RESULT))))
        await pilot.pause()
        shown = str(panel.render())
        assert panel.display and "FINISHED collocated-pi" in shown and "rerun /data/collocated-pi.rrd" in shown
        assert "flexible_mode_damping" in shown
