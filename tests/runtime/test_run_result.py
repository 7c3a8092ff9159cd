"""A served run's result in the status (issue 13.4): once it has ended, the summary's
step metrics, lesson numbers, trips and recording, for the console's Run screen."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from runtime.config.load import load_rig
from runtime.presets import load_preset
from runtime.loop_host import Runtime

pytestmark = [pytest.mark.slow]


def test_a_served_run_reports_its_result_with_the_lesson_numbers(tmp_path: Path) -> None:
    rig, _, _ = load_rig("sim-paper")
    runtime = Runtime(rig, as_fast_as_possible=True, realtime=False)
    runtime.start()
    try:
        exp = load_preset("collocated-pi")
        assert runtime.status().get("run") is None
        runtime.start_run(exp, tmp_path / "lab1.rrd")
        runtime.wait_run(timeout_s=300)
        deadline = time.monotonic() + 120
        while (result := runtime.status()["run"]["result"]).get("computing"):
            assert time.monotonic() < deadline, "the result was never computed"
            time.sleep(0.05)
        assert "error" not in result, result
        assert result["tripped"] is False and result["recording"] == str(tmp_path / "lab1.rrd")
        assert set(result["lesson"]) >= {"motor_steady_error_rad_s", "flexible_mode_damping"}
        assert isinstance(result["lesson"]["motor_steady_error_rad_s"], float)
        assert "motor" in result["metrics"] and "rise_time_s" in result["metrics"]["motor"]
    finally:
        runtime.close()
