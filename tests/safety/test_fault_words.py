"""A drive's 0x603F code is shown in words wherever a trip is shown (issue 11): the
headless summary and its JSON, the recording's trip event, the console's trip line."""

from __future__ import annotations

import io
from pathlib import Path

from console.status import parse_status
from runtime.headless import format_summary, run_headless
from runtime.safety.supervisor import Trip
from runtime.telemetry.readback import read_recording

WORDS = "0x8250 RPDO timeout"


def test_a_drive_fault_code_is_in_words_in_the_summary_and_the_recording(tmp_path: Path) -> None:
    rrd = tmp_path / "fault.rrd"
    code, summary = run_headless("velocity-pi", save=rrd, as_fast_as_possible=True, out=io.StringIO(),
                                 overrides=("duration_s=1.0",),
                                 injections=(f"drive_fault:axis=load,value={0x8250},at_s=0.3",))
    assert code == 2
    first = summary["trips"][0]
    assert first["interlock"] == "drive_fault_load" and WORDS in first["text"]
    trip_lines = [line for line in format_summary(summary).splitlines() if line.startswith("  trip ")]
    assert WORDS in trip_lines[0] and str(0x8250) not in trip_lines[0]  # the code, not a float
    trip = next(e for e in read_recording(rrd).event_records if e.kind == "trip")
    assert WORDS in trip.text and WORDS in trip.data["text"]


def test_the_console_trip_line_shows_the_runtime_words() -> None:
    record = Trip("drive_fault_motor", float(0x8250), 0.0, 0.5, 500).record()
    view = parse_status({"state": "tripped", "run": {"preset": "velocity-pi", "trips": [record]}})
    assert view.first_fault == f"drive_fault_motor: {WORDS} at t=0.500 s (cycle 500)"
