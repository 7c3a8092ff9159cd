"""End to end in a real terminal (tmux, 80x24): `motionbench console` starts a runtime
on the simulator, runs a preset, E-stops it; SIGKILL of the console makes the runtime
apply its on_console_loss policy; a new console attaches to the running runtime.

tmux is not installed by the tests (.ci/run installs it); without it this test skips."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Iterator

import pytest

from runtime.config.load import presets_dir
from runtime.ipc.client import RuntimeClient, runtime_running
from tests.console.conftest import make_test_rig

pytestmark = [pytest.mark.slow, pytest.mark.rt,
              pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed (.ci/run installs it)")]


def console_command() -> list[str]:
    script = Path(sys.executable).with_name("motionbench")
    return [str(script)] if script.exists() else [sys.executable, "-m", "runtime"]


class Tmux:
    """A private tmux server (its own socket name) with 80x24 windows."""

    def __init__(self, name: str, env: dict[str, str]) -> None:
        self.name, self.env = name, env

    def run(self, *args: str) -> str:
        return subprocess.run(["tmux", "-L", self.name, *args], capture_output=True, text=True, check=True,
                              timeout=10).stdout

    def open(self, window: str, command: list[str], cwd: Path) -> int:
        """Start `command` (exec'd: the pane's pid is the command's) in a new window; its pid."""
        env_args = [arg for key, value in self.env.items() for arg in ("-e", f"{key}={value}")]
        shell = "exec " + " ".join(f"'{part}'" for part in command)
        if window == "first":
            self.run("new-session", "-d", "-s", "e2e", "-n", window, "-x", "80", "-y", "24", "-c", str(cwd),
                     *env_args, shell)
            self.run("set-option", "-g", "remain-on-exit", "on")
        else:
            self.run("new-window", "-t", "e2e", "-n", window, "-c", str(cwd), *env_args, shell)
        return int(self.run("display-message", "-p", "-t", f"e2e:{window}", "#{pane_pid}").strip())

    def screen(self, window: str) -> str:
        return self.run("capture-pane", "-p", "-t", f"e2e:{window}")

    def keys(self, window: str, *keys: str) -> None:
        self.run("send-keys", "-t", f"e2e:{window}", *keys)

    def wait_for(self, window: str, predicate: Callable[[str], bool], what: str, timeout_s: float = 30.0) -> str:
        deadline = time.monotonic() + timeout_s
        while not predicate(text := self.screen(window)):
            assert time.monotonic() < deadline, f"never saw {what} on screen:\n{text}"
            time.sleep(0.2)
        return text

    def kill(self) -> None:
        subprocess.run(["tmux", "-L", self.name, "kill-server"], capture_output=True, timeout=10)


def serve_pids(socket_path: Path) -> list[int]:
    """The runtime servers serving this socket (by their command line)."""
    pids = []
    for entry in Path("/proc").iterdir():
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except (OSError, ValueError):
            continue
        if b"serve" in argv and os.fsencode(socket_path) in argv:
            pids.append(int(entry.name))
    return pids


@pytest.fixture
def tmux(tmp_path: Path) -> Iterator[tuple[Tmux, Path]]:
    sock = tmp_path / "rt.sock"
    # The browser lists presets by name; a folder of the two core presets keeps the keys
    # below ("Home", "Down" -> velocity-pi) true however many presets the project grows.
    presets = tmp_path / "presets"
    shutil.copytree(presets_dir() / "rigs", presets / "rigs")
    for name in ("position-cascade", "velocity-pi"):
        shutil.copy(presets_dir() / f"{name}.yaml", presets)
    env = {"MOTIONBENCH_SOCKET": str(sock), "MOTIONBENCH_PRESETS": str(presets), "TERM": "xterm-256color"}
    term = Tmux(f"mb-e2e-{os.getpid()}", env)
    try:
        yield term, sock
    finally:
        term.kill()
        for pid in serve_pids(sock):
            os.kill(pid, signal.SIGTERM)
        deadline = time.monotonic() + 15
        while serve_pids(sock) and time.monotonic() < deadline:
            time.sleep(0.1)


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
