"""`motionbench run --inject` end to end: a teaching fault through the command line,
recorded in the .rrd and the summary; a bad fault refused before anything starts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from runtime.telemetry.readback import read_recording

pytestmark = pytest.mark.slow


def motionbench(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "runtime", *args], capture_output=True, text=True, timeout=120)


def test_inject_option_trips_the_run_and_records_the_fault(tmp_path: Path) -> None:
    rrd, summary = tmp_path / "fault.rrd", tmp_path / "fault.json"
    done = motionbench("run", "velocity-pi", "--headless", "--as-fast-as-possible", "--save", str(rrd),
                       "--summary", str(summary), "--inject", "drive_fault:axis=load,value=0x4210,at_s=1.0")
    assert done.returncode == 2, done.stderr  # 2: an interlock tripped
    trips = json.loads(summary.read_text())["trips"]
    assert trips[0]["interlock"] == "drive_fault_load" and trips[0]["value"] == 0x4210
    events = read_recording(rrd).event_records
    kinds = [e.kind for e in events]
    assert kinds.index("inject") < kinds.index("trip") < kinds.index("end")  # in the order they happened
    trip = events[kinds.index("trip")]
    assert "0x4210 excess temperature (device)" in trip.text and trip.time_s == pytest.approx(1.0)


@pytest.mark.parametrize("bad, words", [("melt:at_s=1", "unknown fault"), ("encoder_jump:value=inf", "finite")])
def test_bad_inject_option_starts_nothing(tmp_path: Path, bad: str, words: str) -> None:
    rrd = tmp_path / "never.rrd"
    done = motionbench("run", "velocity-pi", "--headless", "--as-fast-as-possible", "--save", str(rrd),
                       "--inject", bad)
    assert done.returncode == 2 and words in done.stderr  # 2: a run that could not start (issue 18)
    assert "Traceback" not in done.stderr and not rrd.exists()
