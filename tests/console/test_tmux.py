"""End to end in a real terminal (tmux, 80x24): `motionbench console` starts a runtime
on the simulator, runs a preset, E-stops it; SIGKILL of the console makes the runtime
apply its on_console_loss policy; a new console attaches to the running runtime.

tmux is not installed by the tests (.ci/run installs it); without it this test skips."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path
from typing import Iterator

import pytest

from runtime.ipc.client import runtime_running
from tests.console.conftest import make_test_rig
from tests.console.terminal import (Tmux, console_command, console_env, run_estop_kill_and_reattach, serve_pids,
                                    stop_servers)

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
    term.attach(tmp_path)  # the operator's terminal: a session without a client is an absent operator
    term.wait_for("first", lambda s: "IDLE" in s and "E-STOP" in s and "tunable live" in s,
                  "the console attached to a new runtime")
    time.sleep(0.5)  # let the first layout settle before typing
    assert runtime_running(sock) and len(serve_pids(sock)) == 1  # it started the runtime

    run_estop_kill_and_reattach(term, term.keys, {"home": "Home", "down": "Down", "ctrl_e": "C-e"},
                                console_pid, sock, command, tmp_path)
