"""Crash loss under load (issue 18): SIGKILL of the process that holds the forwarder
mid-run loses at most 200 ms of the recording with the machine busy (spinners started
once the run goes, on top of whatever else runs), and the project's readback reads the
killed file (no footer).

The child is a headless run (`Runtime(exit_when_idle=True)` and `start_run`, as
runtime.headless does); the test reads the loop's run time from its control block right
before the kill, so `run time at the kill - last recorded time` is the loss.
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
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

from runtime.loop.control import ControlBlock
from runtime.telemetry.readback import read_recording

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
SPINNERS = 12  # load ~12 on two cores, as in issue 18
MAX_LOSS_S = 0.2

CHILD = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from runtime.presets import load_preset
    from runtime.loop_host import Runtime

    exp = load_preset("velocity-pi", None, ("duration_s=30",))
    runtime = Runtime(exp.rig, exit_when_idle=True)
    runtime.start()
    print("control", runtime.control.name, flush=True)
    runtime.start_run(exp, Path(sys.argv[1]))
    while True:
        time.sleep(1.0)
""")


def _spin() -> None:
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG: never outlive the test
    while True:
        pass


class BusyMachine:
    """Spinners at normal priority, started once the run goes: a start-up under this load
    takes minutes (the loop process imports numpy at a fraction of a core)."""

    def __init__(self) -> None:
        self.spinners: list[mp.Process] = []

    def start(self) -> None:
        self.spinners = [mp.get_context("fork").Process(target=_spin, daemon=True) for _ in range(SPINNERS)]
        for spinner in self.spinners:
            spinner.start()

    def stop(self) -> None:
        for spinner in self.spinners:
            spinner.kill()
            spinner.join(10)


@pytest.fixture
def busy_machine():  # noqa: ANN201
    machine = BusyMachine()
    try:
        yield machine
    finally:
        machine.stop()


def kill_mid_run(path: Path, kill_at_s: float, machine: BusyMachine) -> float:
    """Start the child, load the machine once its run goes, SIGKILL the child once the loop
    has run `kill_at_s`; returns the loop's run time read just before the kill."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE, text=True, env=env)
    control = None
    try:
        word, name = child.stdout.readline().split()
        assert word == "control", word
        control = ControlBlock.attach(name)  # the loop's own clock, read here
        deadline = time.monotonic() + 120.0
        while (run_time_s := control["run_time_s"]) < kill_at_s:
            if run_time_s > 0.0 and not machine.spinners:
                machine.start()
            assert child.poll() is None and time.monotonic() < deadline, "the child's run never got going"
            time.sleep(0.005)
        run_time_s = control["run_time_s"]
        os.kill(child.pid, signal.SIGKILL)
        child.wait(60)
        return run_time_s
    finally:
        if control is not None:
            control.close()
        if child.poll() is None:
            child.kill()
            child.wait(60)


@pytest.mark.parametrize("kill_at_s", [1.5, 2.7])
def test_sigkill_under_load_loses_at_most_200_ms_and_the_file_reads_back(tmp_path: Path,
                                                                         busy_machine: BusyMachine,
                                                                         kill_at_s: float) -> None:
    path = tmp_path / "killed.rrd"
    killed_at_s = kill_mid_run(path, kill_at_s, busy_machine)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        rec = read_recording(path)
    assert not rec.has_footer  # a killed writer writes none: read all the same
    cycles = rec.signal_cycles["motor.velocity_rad_s"]
    assert np.array_equal(cycles, np.arange(len(cycles)))  # what is there is whole and in order
    recorded_s = float(np.nanmax(rec.time_s))
    assert killed_at_s - recorded_s <= MAX_LOSS_S, f"lost {1000 * (killed_at_s - recorded_s):.0f} ms"


def test_a_killed_file_cut_inside_a_message_reads_back_up_to_its_last_whole_message(tmp_path: Path) -> None:
    # a writer killed mid-write leaves part of a message at the end: rerun's reader refuses
    # the whole file ("Message payload ... exceeds file size"); the readback reads the rest
    path = tmp_path / "killed.rrd"
    kill_mid_run(path, 1.0, BusyMachine())
    data = path.read_bytes()
    for share in (0.5, 0.77, 0.93):
        cut = tmp_path / f"cut-{share}.rrd"
        cut.write_bytes(data[: int(len(data) * share)])
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("always")
            rec = read_recording(cut)
        cycles = rec.signal_cycles["motor.velocity_rad_s"]
        assert len(cycles) > 0 and np.array_equal(cycles, np.arange(len(cycles)))
        assert rec.truncated_bytes > 0 and rec.path == cut
    garbage = tmp_path / "not.rrd"
    garbage.write_bytes(b"RRF2" + bytes(100))
    with pytest.raises(ValueError, match="not a readable recording|no recording"):
        read_recording(garbage)
