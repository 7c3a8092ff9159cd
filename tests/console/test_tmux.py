"""End to end in a real terminal (tmux, 80x24): `motionbench console` starts a runtime
on the simulator, runs a preset, E-stops it; SIGKILL of the console makes the runtime
apply its on_console_loss policy; a new console attaches to the running runtime.

tmux is not installed by the tests (.ci/run installs it); without it this test skips."""

from __future__ import annotations

import os
import shutil
import signal
import time
from pathlib import Path
from typing import Iterator

import pytest

from runtime.ipc.client import RuntimeClient, runtime_running
from tests.console.conftest import make_test_rig
from tests.console.terminal import Tmux, console_command, console_env, serve_pids, stop_servers

pytestmark = [pytest.mark.slow, pytest.mark.rt,
              pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed (.ci/run installs it)")]


@pytest.fixture
def tmux(tmp_path: Path) -> Iterator[tuple[Tmux, Path]]:
    env, sock = console_env(tmp_path, term="xterm-256color")
    term = Tmux(f"mb-e2e-{os.getpid()}", env)
    try:
        yield term, sock
    finally:
        term.kill()
        stop_servers(sock)


def test_console_in_tmux_run_estop_kill_and_reattach(tmux: tuple[Tmux, Path], tmp_path: Path) -> None:
    term, sock = tmux
    rig = make_test_rig(tmp_path)
    command = [*console_command(), "console", "--rig", str(rig), "--save-dir", str(tmp_path / "rec"),
               "--set", "duration_s=60"]
    assert not runtime_running(sock)
    console_pid = term.open("first", command, tmp_path)
    term.wait_for("first", lambda s: "IDLE" in s and "E-STOP" in s and "tunable live" in s,
                  "the console attached to a new runtime")
    time.sleep(0.5)  # let the first layout settle before typing
    assert runtime_running(sock) and len(serve_pids(sock)) == 1  # it started the runtime

    term.keys("first", "1", "Home", "Down")  # position-cascade, velocity-pi: pick velocity-pi
    term.keys("first", "s")
    term.wait_for("first", lambda s: "RUNNING" in s and "velocity-pi" in s and "torque ON" in s
                  and "plots (p)" in s, "the run in the run view")
    term.keys("first", "C-e")
    term.wait_for("first", lambda s: "TRIPPED" in s, "the trip")
    term.wait_for("first", lambda s: "first fault: estop" in s and "torque off" in s, "the latched E-stop")
    term.keys("first", "R")
    term.wait_for("first", lambda s: "IDLE" in s, "idle after the reset")

    term.keys("first", "s")  # a new run, then the console dies without a word
    term.wait_for("first", lambda s: "RUNNING" in s, "the second run")
    os.kill(console_pid, signal.SIGKILL)
    with RuntimeClient(sock, timeout_s=5.0) as client:
        deadline = time.monotonic() + 30
        while not (status := client.call("status")).get("run", {}).get("ended"):
            assert time.monotonic() < deadline, f"the runtime did not stop the run: {status}"
            time.sleep(0.1)
        assert status["state"] == "tripped" and status["loop_alive"]
        assert status["run"]["trips"][0]["interlock"] == "console_heartbeat"  # rig: on_console_loss: safe_stop
        assert status["live"]["torque_on"] == 0.0

    term.open("second", command, tmp_path)  # a new console attaches; it does not start another runtime
    term.wait_for("second", lambda s: "TRIPPED" in s and "velocity-pi" in s and "tunable live" in s,
                  "the running runtime's state")
    assert len(serve_pids(sock)) == 1
    time.sleep(0.5)
    term.keys("second", "2")
    term.wait_for("second", lambda s: "first fault: console_heartbeat" in s, "the heartbeat trip")
    term.keys("second", "R")
    term.wait_for("second", lambda s: "IDLE" in s, "idle after the reset from the new console")
