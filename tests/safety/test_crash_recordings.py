"""Recordings that survive (issue 4): SIGKILL of the loop process or of the process
holding the forwarder during a run. The .rrd is read back with rerun's own tooling
(`runtime.telemetry.readback`, rerun's `RrdReader`) and must hold every cycle up to
the last 200 ms before the kill, and the trip event of a run that tripped."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from runtime.presets import load_preset
from runtime.loop_host import Runtime
from runtime.telemetry.readback import read_recording

pytestmark = pytest.mark.slow
PERIOD_S = 0.001


def read_back(path: Path):  # noqa: ANN201 - a readback.Recording
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a killed writer leaves no footer
        return read_recording(path)


def test_sigkill_of_the_loop_process_leaves_a_complete_recording(tmp_path: Path) -> None:
    exp = load_preset("velocity-pi", None, ("duration_s=30", "safety.following_error_min_rad=0.3",
                                               "safety.following_error_max_rad=0.3"))
    runtime = Runtime(exp.rig)  # SCHED_FIFO where allowed: a loaded machine must not stall it into a trip
    runtime.start()
    path = tmp_path / "loop-killed.rrd"
    try:
        run = runtime.start_run(exp, path)
        deadline = time.monotonic() + 30.0
        while runtime.control["run_time_s"] < 1.0:
            assert not run.ended.is_set(), run.info  # the run must still be going when killed
            assert time.monotonic() < deadline
            time.sleep(0.01)
        os.kill(runtime.process.pid, signal.SIGKILL)
        runtime.wait_run(timeout_s=30)
        assert run.info["tripped"] and "loop process" in run.info["fault"]
    finally:
        runtime.close()
    rec = read_back(path)
    assert rec.has_footer  # the forwarder outlived the loop and closed the file
    cycles = rec.signal_cycles["motor.velocity_rad_s"]
    recorded = run.signals()["cycle"]
    assert len(cycles) >= 1000 and np.array_equal(cycles, np.arange(len(cycles)))
    assert np.array_equal(cycles, recorded)  # every row the loop published reached the file
    faults = [e for e in rec.event_records if e.kind == "fault"]
    assert faults and "loop process" in faults[0].text and faults[0].cycle == cycles[-1]


CHILD = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from runtime.backends.faults import parse_fault
    from runtime.presets import load_preset
    from runtime.loop_host import Runtime

    def main():
        exp = load_preset("velocity-pi", None, ("duration_s=30", "safety.following_error_min_rad=0.3",
                                               "safety.following_error_max_rad=0.3"))
        runtime = Runtime(exp.rig)
        runtime.start()
        print("loop", runtime.process.pid, flush=True)
        # a load torque the drives cannot brake: following error trips, braking lasts 2 s
        runtime.inject("external_torque", "load", 0.4, 1.0, None)
        runtime.start_run(exp, Path(sys.argv[1]))
        while True:
            print("t", runtime.control["run_time_s"], int(runtime.control["state"]), flush=True)
            time.sleep(0.01)

    if __name__ == "__main__":
        main()
""")


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(") ")[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state not in ("Z", "X")  # a zombie has exited; only its parent has not reaped it


def test_sigkill_of_the_forwarder_loses_at_most_200_ms_and_keeps_the_trip(tmp_path: Path) -> None:
    script, path = tmp_path / "child.py", tmp_path / "server-killed.rrd"
    script.write_text(CHILD)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    child = subprocess.Popen([sys.executable, str(script), str(path)], stdout=subprocess.PIPE, text=True, env=env)
    loop_pid, last_t, tripped_since = None, 0.0, None
    deadline = time.monotonic() + 60.0
    try:
        for line in child.stdout:
            assert time.monotonic() < deadline, "the child's run never tripped"
            word, *rest = line.split()
            if word == "loop":
                loop_pid = int(rest[0])
                continue
            last_t, state = float(rest[0]), int(rest[1])
            if state == 3 and tripped_since is None:
                tripped_since = last_t
            if tripped_since is not None and last_t > tripped_since + 0.4:
                break  # tripped, still braking against the load: kill the forwarder now
        os.kill(child.pid, signal.SIGKILL)
        child.wait(30)
    finally:
        if child.poll() is None:
            child.kill()
    assert loop_pid is not None and tripped_since is not None
    rec = read_back(path)
    cycles = rec.signal_cycles["motor.velocity_rad_s"]
    # everything the loop had done 200 ms before the kill is in the file, once, in order
    must_have = round((last_t - 0.2) / PERIOD_S)
    assert len(cycles) >= must_have and np.array_equal(cycles[:must_have], np.arange(must_have))
    trips = [e for e in rec.event_records if e.kind == "trip"]
    assert trips and trips[0].data["interlock"] == "following_error"
    # the orphaned loop notices its server is gone, brakes and ends: no bench left running
    deadline = time.monotonic() + 10.0
    while _alive(loop_pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(loop_pid)
