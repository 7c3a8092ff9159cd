"""Demos played for real: one runtime on the simulator, one run per step, to the end, to
a trip, with the duty limit's rests, and ended by an E-stop from a second session."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import pytest

from runtime.cli import main
from runtime.demo.host import DemoHost
from runtime.demo.schema import load_demo
from runtime.ipc.client import RuntimeClient
from runtime.loop_host import Runtime


def write_demo(folder: Path, steps: str, extra: str = "") -> Path:
    path = folder / "d.yaml"
    path.write_text(f"name: d\ndescription: a test demo\nunattended: true\nrest_s: 0.5\n{extra}steps:\n{steps}")
    return path


SHORT = "  - preset: velocity-pi\n    set: {duration_s: 1.0}\n    caption: one\n"


def play(path: Path, save_dir: Path | None = None) -> tuple[DemoHost, Runtime]:
    loaded = load_demo(path)
    runtime = Runtime(loaded.rig, as_fast_as_possible=True)
    runtime.start()
    host = DemoHost(runtime, loaded.rig_path, as_fast_as_possible=True)
    host.start(loaded, save_dir)
    host.wait(120.0)
    assert not host.active, "the demo did not end"
    return host, runtime


def test_a_demo_plays_to_its_end_as_fast_as_possible(tmp_path: Path, capsys) -> None:
    steps = SHORT + "  - preset: position-cascade\n    set: {duration_s: 1.0}\n    repeat: 2\n"
    path = write_demo(tmp_path, steps, "repeat: 2\n")
    (tmp_path / "rec").mkdir()
    planted = tmp_path / "rec" / "d-r001-s01-velocity-pi.rrd"
    planted.write_bytes(b"an earlier recording")
    code = main(["demo", str(path), "--headless", "--as-fast-as-possible", "--save-dir", str(tmp_path / "rec")])
    out = capsys.readouterr().err
    assert code == 0, out
    assert "demo d: finished" in out
    names = sorted(p.name for p in (tmp_path / "rec").glob("*.rrd"))
    assert names == ["d-r001-s01-velocity-pi-2.rrd", "d-r001-s01-velocity-pi.rrd", "d-r001-s02-2-position-cascade.rrd",
                     "d-r001-s02-position-cascade.rrd", "d-r002-s01-velocity-pi.rrd",
                     "d-r002-s02-2-position-cascade.rrd", "d-r002-s02-position-cascade.rrd"]
    assert planted.read_bytes() == b"an earlier recording"  # never overwritten
    assert all(p.stat().st_size > 10_000 for p in (tmp_path / "rec").glob("*.rrd") if p != planted)


def test_a_trip_in_step_two_stops_the_playlist_latched(tmp_path: Path) -> None:
    # step 2's overspeed limit (2 rad/s) lies below its 10 rad/s step: a real interlock trip
    tripping = "  - preset: velocity-pi\n    set: {duration_s: 1.0, safety.overspeed_rad_s: 2.0}\n"
    path = write_demo(tmp_path, SHORT + tripping + SHORT)
    host, runtime = play(path, tmp_path)
    try:
        state = host.runner.state
        assert state.state == "tripped" and state.runs_done == 2
        assert "overspeed" in state.reason and "latched" in state.reason
        assert host.status()["current"]["step"] == 1
        assert sorted(p.name for p in tmp_path.glob("*.rrd")) == ["d-r001-s01-velocity-pi.rrd",
                                                                   "d-r001-s02-velocity-pi.rrd"]
        assert runtime.status()["state"] == "tripped"  # no automatic reset, ever
    finally:
        runtime.close()


def test_the_duty_limit_inserts_rests(tmp_path: Path) -> None:
    # three runs of 1 s, 0.5 s apart, against 2.5 s per hour: the third waits until 0.5 s of
    # the first has left the hour that ends with it: from t = 3 s to t = 3599.5 s
    path = write_demo(tmp_path, SHORT.replace("caption: one", "repeat: 3"), "duty: {moving_s_per_hour: 2.5}\n")
    host, runtime = play(path)
    try:
        state = host.runner.state
        assert state.state == "finished" and state.runs_done == 3
        assert state.rests_inserted_s == pytest.approx(3596.5, abs=0.05)
    finally:
        runtime.close()


def e_stopped_headless_demo(tmp_path: Path, e_stop: Callable[[subprocess.Popen, Path], None]) -> tuple[int, str]:
    """A headless demo of three 2 s runs, E-stopped by `e_stop(demo, socket)` once its first
    run moves the bench; (exit code, output)."""
    path = write_demo(tmp_path, "  - preset: velocity-pi\n    set: {duration_s: 2.0}\n    repeat: 3\n")
    sock = tmp_path / "s" / "rt.sock"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    demo = subprocess.Popen([sys.executable, "-m", "runtime.cli", "demo", str(path), "--headless", "--socket", str(sock),
                             "--save-dir", str(tmp_path / "rec")], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env=env, text=True)
    try:
        client = RuntimeClient(sock, timeout_s=10.0)
        deadline = time.monotonic() + 120
        while True:  # until the first run moves the bench (a loaded machine: no fixed time)
            assert demo.poll() is None, demo.stdout.read()
            assert time.monotonic() < deadline, "the demo never started its first run"
            if sock.exists():
                status = client.call("status")
                if (status.get("demo") or {}).get("state") == "running" and status["live"]["run_time_s"] > 0.5:
                    break
            time.sleep(0.05)
        e_stop(demo, sock)
        out, _ = demo.communicate(timeout=120)
    finally:
        if demo.poll() is None:
            demo.kill()
            demo.wait()
    return demo.returncode, out


@pytest.mark.slow
def test_an_estop_from_a_second_session_ends_a_headless_demo(tmp_path: Path) -> None:
    code, out = e_stopped_headless_demo(tmp_path, lambda demo, sock: assert_ok(main(["estop", "--socket", str(sock)])))
    assert code == 2, out
    assert "TRIPPED" in out and "estop" in out
    assert len(list((tmp_path / "rec").glob("*.rrd"))) == 1  # later steps never started


@pytest.mark.slow
def test_sigusr1_e_stops_a_headless_demo(tmp_path: Path) -> None:
    # before: the signal's handler called `.estop` on the Runtime, which has none: the task
    # raised, nothing stopped, and the demo played on to its end (exit 0)
    code, out = e_stopped_headless_demo(tmp_path, lambda demo, _: demo.send_signal(signal.SIGUSR1))
    assert code == 2, out
    assert "TRIPPED" in out and "estop" in out
    assert "Traceback" not in out  # a client still connected at the end is closed quietly
    assert len(list((tmp_path / "rec").glob("*.rrd"))) == 1  # later steps never started


def assert_ok(exit_code: int) -> None:
    assert exit_code == 0
