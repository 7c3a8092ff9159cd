"""The end of a run is a handshake (issue 11.1): whatever the load, the summary says exactly
what the recording says. 200 run ends as fast as possible, with and without trips: 196 in
one runtime (served runs) and 4 headless, whose loop process exits right after "ended"
(an orderly end, never "loop process died"); each summary's trips against the recording's
trip events, zero mismatches."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

from runtime.config.load import load_rig
from runtime.headless import build_summary, run_headless
from runtime.presets import load_preset
from runtime.loop_host import Runtime
from runtime.telemetry.readback import read_recording

pytestmark = pytest.mark.slow

SERVED_RUNS = 196
HEADLESS_RUNS = 4  # each spawns a loop process: seconds apiece on a loaded machine
DURATION_S = 0.05


def recorded_trips(path: Path) -> list[tuple[str, int]]:
    return [(e.data["interlock"], e.data["cycle"]) for e in read_recording(path).event_records if e.kind == "trip"]


def summary_mismatch(summary: dict, path: Path) -> str | None:
    recorded = recorded_trips(path)
    reported = [(t["interlock"], t["cycle"]) for t in summary["trips"][:1]]  # the first trip is the event
    if recorded != reported or summary["tripped"] != bool(recorded) or summary["fault"] is not None:
        return f"{path.name}: summary {summary['trips']} (fault {summary['fault']}), recording {recorded}"
    return None


def test_every_run_end_reports_what_the_recording_holds(tmp_path: Path) -> None:
    rig, _, _ = load_rig("sim-paper")
    runtime = Runtime(rig, as_fast_as_possible=True, realtime=False)
    runtime.start()
    exp = load_preset("velocity-pi", overrides=(f"duration_s={DURATION_S}",))
    mismatches, trips = [], 0
    try:
        for n in range(SERVED_RUNS):
            if n % 3 == 1:  # a drive fault at 20 ms, at rest: the run trips, the reset may follow
                runtime.inject("drive_fault", "motor", None, 0.02, 0.01)  # gone before the run ends
            save = tmp_path / f"served-{n}.rrd"
            run = runtime.start_run(exp, save)
            runtime.wait_run(timeout_s=120)
            summary = build_summary(exp, run, runtime.realtime_report)
            mismatches.append(summary_mismatch(summary, save))
            if summary["tripped"]:
                trips += 1
                runtime.clear_faults()
                runtime.call("reset")
            save.unlink()
    finally:
        runtime.close()
    for n in range(HEADLESS_RUNS):
        save = tmp_path / f"headless-{n}.rrd"
        injections = ("drive_fault:at_s=0.02,duration_s=0.01",) if n % 2 else ()
        code, summary = run_headless("velocity-pi", overrides=(f"duration_s={DURATION_S}",), save=save,
                                     as_fast_as_possible=True, injections=injections, out=open(os.devnull, "w"))
        assert code == (2 if injections else 0), summary
        mismatches.append(summary_mismatch(summary, save))
        trips += bool(injections)
    assert [m for m in mismatches if m] == []
    assert trips == SERVED_RUNS // 3 + HEADLESS_RUNS // 2


def test_a_loop_process_that_dies_is_told_as_such(tmp_path: Path) -> None:
    rig, _, _ = load_rig("sim-paper")
    runtime = Runtime(rig, realtime=False)
    runtime.start()
    try:
        run = runtime.start_run(load_preset("velocity-pi", overrides=("duration_s=30",)), tmp_path / "killed.rrd")
        os.kill(runtime.process.pid, signal.SIGKILL)
        runtime.wait_run(timeout_s=120)
        status = runtime.status()
        assert status["state"] == "loop_dead" and not status["loop_alive"], status
        assert "loop process died (exit code -9)" in status["fault"]
        assert run.info["fault"] == "loop process died (exit code -9)" and run.info["tripped"]
    finally:
        runtime.close()
    kinds = [e.kind for e in read_recording(tmp_path / "killed.rrd").event_records]
    assert kinds[0] == "start" and kinds[-1] == "fault"


def test_closing_the_runtime_mid_run_completes_the_recording_and_no_thread_fails(tmp_path: Path) -> None:
    failures: list[str] = []
    previous_hook = threading.excepthook
    threading.excepthook = lambda args: failures.append(f"{args.thread.name}: {args.exc_type.__name__}: {args.exc_value}")
    try:
        rig, _, _ = load_rig("sim-paper")
        runtime = Runtime(rig, realtime=False)
        runtime.start()
        try:
            run = runtime.start_run(load_preset("velocity-pi", overrides=("duration_s=30",)), tmp_path / "cut.rrd")
            deadline = time.monotonic() + 60
            while run.rows.rows < 200:  # under way, rows in the recording
                assert time.monotonic() < deadline
                time.sleep(0.01)
        finally:
            runtime.close()  # the loop exits mid-run; the pipe reader ends the run before the ring goes
        assert run.ended.is_set() and failures == []
    finally:
        threading.excepthook = previous_hook
    recording = read_recording(tmp_path / "cut.rrd")
    assert recording.has_footer and [e.kind for e in recording.event_records][0] == "start"
