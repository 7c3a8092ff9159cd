"""What the real-terminal end-to-end tests (test_tmux.py, test_screen.py) share: the
console's command line, a presets folder whose browser order the key presses rely on,
the environment the console runs in, finding (and stopping) the runtime it spawned,
a private tmux server to type into and read, and the operator's scenario both run."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

from runtime.config.load import presets_dir
from runtime.ipc.client import RuntimeClient
from tests.console.pty_terminal import FakeTerminal

TEST_PRESETS = ("position-cascade", "velocity-pi")
"""The browser lists presets by name; a folder of these two core presets keeps the keys
the tests type ("Home", "Down" -> velocity-pi) true however many presets the project grows."""


def console_command() -> list[str]:
    """`motionbench` of this venv, or `python -m runtime` when the script is not installed."""
    script = Path(sys.executable).with_name("motionbench")
    return [str(script)] if script.exists() else [sys.executable, "-m", "runtime"]


def make_test_presets(folder: Path) -> Path:
    """A presets folder with the rigs and `TEST_PRESETS` only; its path."""
    presets = folder / "presets"
    shutil.copytree(presets_dir() / "rigs", presets / "rigs")
    for name in TEST_PRESETS:
        shutil.copy(presets_dir() / f"{name}.yaml", presets)
    return presets


def console_env(folder: Path, term: str) -> tuple[dict[str, str], Path]:
    """The variables the console runs with (own socket, own presets, `term` as TERM) and the socket."""
    sock = folder / "rt.sock"
    env = {"MOTIONBENCH_SOCKET": str(sock), "MOTIONBENCH_PRESETS": str(make_test_presets(folder)), "TERM": term}
    return env, sock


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


def stop_servers(socket_path: Path, timeout_s: float = 15.0) -> None:
    """SIGTERM the runtime servers of this socket and wait (up to `timeout_s`, s) for them to go."""
    for pid in serve_pids(socket_path):
        try:
            os.kill(pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    deadline = time.monotonic() + timeout_s
    while serve_pids(socket_path) and time.monotonic() < deadline:
        time.sleep(0.1)


def wait_for_screen(read: Callable[[], str], predicate: Callable[[str], bool], what: str,
                    timeout_s: float = 90.0) -> str:
    """Poll `read()` (the terminal's text) until `predicate` holds; the text. Fails naming `what`."""
    deadline = time.monotonic() + timeout_s
    while not predicate(text := read()):
        assert time.monotonic() < deadline, f"never saw {what} on screen:\n{text}"
        time.sleep(0.2)
    return text


def client_env(term: str = "xterm-256color") -> dict[str, str]:
    """The environment of an operator's terminal outside any multiplexer."""
    return {key: value for key, value in os.environ.items() if key not in ("TMUX", "TMUX_PANE", "STY", "WINDOW")} \
        | {"TERM": term}


class Tmux:
    """A private tmux server (its own socket name) with 80x24 windows."""

    def __init__(self, name: str, env: dict[str, str]) -> None:
        self.name, self.env = name, env
        self.clients: list[FakeTerminal] = []

    def attach(self, cwd: Path) -> FakeTerminal:
        """An operator's terminal attached to the session (a session without one is an
        absent operator: the console withholds its heartbeat). 80x25, so that the pane
        keeps 80x24 under tmux's status line. Closed by `kill`."""
        client = FakeTerminal(["tmux", "-L", self.name, "attach", "-t", "e2e"], client_env(), cwd, rows=25)
        self.clients.append(client)
        return client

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

    def wait_for(self, window: str, predicate: Callable[[str], bool], what: str, timeout_s: float = 90.0) -> str:
        return wait_for_screen(lambda: self.screen(window), predicate, what, timeout_s)

    def kill(self) -> None:
        try:
            subprocess.run(["tmux", "-L", self.name, "kill-server"], capture_output=True, timeout=10)
        finally:
            for client in self.clients:
                client.close()


def run_estop_kill_and_reattach(term: Any, press: Callable[..., None], keys: dict[str, str], console_pid: int,
                                sock: Path, command: list[str], cwd: Path) -> None:
    """The operator's scenario in a real terminal, after the first console has attached.

    Start velocity-pi, see it run, E-stop, see the latch, reset; start again and SIGKILL
    the console: the runtime safe-stops on the lost heartbeat; a second console attaches
    to the same runtime, shows the trip and resets it. `press(window, *keys)` types into
    the terminal; `keys` names its "home", "down" and "ctrl_e" keys.
    """
    press("first", "1", keys["home"], keys["down"])  # position-cascade, velocity-pi: pick velocity-pi
    press("first", "s")
    term.wait_for("first", lambda s: "RUNNING" in s and "velocity-pi" in s and "torque ON" in s
                  and "plots (p)" in s, "the run in the run view")
    press("first", keys["ctrl_e"])
    term.wait_for("first", lambda s: "TRIPPED" in s, "the trip")
    term.wait_for("first", lambda s: "!! TRIPPED !! E-stop pressed" in s and "torque off" in s, "the latched E-stop")
    # the banner (which stands for the first fault line while it shows) says it at the trip; R resets once the bench stands still,
    # which the run's result (shown once the run has ended, at rest) says
    term.wait_for("first", lambda s: "TRIPPED velocity-pi after" in s, "the tripped run's result, at rest")
    press("first", "R")
    term.wait_for("first", lambda s: "IDLE" in s, "idle after the reset")

    press("first", "s")  # a new run, then the console dies without a word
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

    term.open("second", command, cwd)  # a new console attaches; it does not start another runtime
    term.wait_for("second", lambda s: "TRIPPED" in s and "velocity-pi" in s and "tunable live" in s,
                  "the running runtime's state")
    assert len(serve_pids(sock)) == 1
    time.sleep(0.5)
    press("second", "2")
    term.wait_for("second", lambda s: "!! TRIPPED !!" in s and "console_heartbeat" in s, "the heartbeat trip")
    press("second", "R")
    term.wait_for("second", lambda s: "IDLE" in s, "idle after the reset from the new console")
