"""End to end in GNU screen (80x24): `motionbench console` starts a runtime on the
simulator, runs velocity-pi, E-stops it with ctrl+e (which screen's escape key, ctrl+a,
does not take), resets it with R; SIGKILL of the console makes the runtime apply its
on_console_loss policy; a new console in a second window attaches to the running runtime.

The screen is read with `hardcopy`, which in screen 4.x keeps only the low byte of each
cell: ASCII text reads true, box-drawing characters do not. What screen really draws
(box characters, colours) is checked by looking at it from an outer tmux terminal.

screen is not installed by the tests (.ci/run installs it); without it these tests skip."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import time
from pathlib import Path
from typing import Callable, Iterator

import pytest

from runtime.ipc.client import RuntimeClient, runtime_running
from tests.console.conftest import make_test_rig
from tests.console.pty_terminal import FakeTerminal
from tests.console.terminal import (Tmux, console_command, console_env, run_estop_kill_and_reattach, serve_pids,
                                    stop_servers, wait_for_screen)

pytestmark = [pytest.mark.slow, pytest.mark.rt,
              pytest.mark.skipif(shutil.which("screen") is None, reason="GNU screen is not installed (.ci/run installs it)")]

SCREENRC = """\
startup_message off
escape ^Aa
defutf8 on
zombie kr
term screen-256color
"""
"""A private screenrc: no banner, the default escape key ctrl+a spelled out, UTF-8 windows,
dead windows kept (so the session outlives the SIGKILLed console), TERM=screen-256color."""

CTRL_E = "\x05"
DOWN = "\x1b[B"
HOME = "\x1b[H"


class Screen:
    """A detached GNU screen session of its own (name, screenrc, 80x24 windows)."""

    def __init__(self, name: str, folder: Path, env: dict[str, str]) -> None:
        self.name, self.folder = name, folder
        self.rc = folder / "screenrc"
        self.rc.write_text(SCREENRC)
        outer = {key: value for key, value in os.environ.items() if key not in ("STY", "TMUX", "WINDOW")}
        self.env = {**outer, **env}
        self.displays: list[FakeTerminal] = []

    def run(self, *args: str) -> None:
        subprocess.run(["screen", "-S", self.name, *args], capture_output=True, check=True, timeout=10,
                       env=self.env)

    def open(self, window: str, command: list[str], cwd: Path) -> int:
        """Start `command` (exec'd, so the window's pid is the command's) in a new window; its pid."""
        pid_file = self.folder / f"{window}.pid"
        shell = f"echo $$ > '{pid_file}'; exec " + " ".join(f"'{part}'" for part in command)
        if window == "first":
            subprocess.run(["screen", "-c", str(self.rc), "-U", "-dmS", self.name, "-t", window, "sh", "-c", shell],
                           check=True, timeout=10, cwd=cwd, env=self.env)
        else:
            self.run("-X", "screen", "-t", window, "sh", "-c", shell)
        wait_for_screen(lambda: pid_file.read_text() if pid_file.exists() else "", str.strip, f"the pid of {window}",
                        timeout_s=10)
        return int(pid_file.read_text())

    def screen(self, window: str) -> str:
        """The window's text by `hardcopy` (non-ASCII cells read as their low byte)."""
        copy = self.folder / f"{window}.hardcopy"
        copy.unlink(missing_ok=True)
        self.run("-p", window, "-X", "hardcopy", str(copy))
        deadline = time.monotonic() + 5
        while not copy.exists() and time.monotonic() < deadline:  # the server writes it after -X returns
            time.sleep(0.05)
        return copy.read_bytes().decode("latin-1") if copy.exists() else ""

    def stuff(self, window: str, *keys: str) -> None:
        """Type `keys` (bytes as the terminal sends them) into the window."""
        for key in keys:
            self.run("-p", window, "-X", "stuff", key)

    def wait_for(self, window: str, predicate: Callable[[str], bool], what: str, timeout_s: float = 30.0) -> str:
        return wait_for_screen(lambda: self.screen(window), predicate, what, timeout_s)

    def attach(self, cwd: Path) -> None:
        """An operator's display on the session (`screen -x`, on a pty of its own): a
        session without one is an absent operator, whose console withholds its heartbeat."""
        self.displays.append(FakeTerminal(["screen", "-x", self.name], {**self.env, "TERM": "xterm-256color"}, cwd))

    def kill(self) -> None:
        try:
            subprocess.run(["screen", "-S", self.name, "-X", "quit"], capture_output=True, timeout=10, env=self.env)
        finally:
            for display in self.displays:
                display.close()


@pytest.fixture
def screen(tmp_path: Path) -> Iterator[tuple[Screen, Path]]:
    env, sock = console_env(tmp_path, term="screen-256color")
    term = Screen(f"mb-e2e-{os.getpid()}", tmp_path, env)
    try:
        yield term, sock
    finally:
        term.kill()
        stop_servers(sock)


def test_console_in_screen_run_estop_reset_kill_and_reattach(screen: tuple[Screen, Path], tmp_path: Path) -> None:
    term, sock = screen
    command = [*console_command(), "console", "--rig", str(make_test_rig(tmp_path)),
               "--save-dir", str(tmp_path / "rec"), "--set", "duration_s=60"]
    assert not runtime_running(sock)
    console_pid = term.open("first", command, tmp_path)
    term.attach(tmp_path)
    first = term.wait_for("first", lambda s: "IDLE" in s and "tunable live" in s and "E-STOP  s Start" in s,
                          "the console attached to a new runtime, drawn down to its footer")
    assert runtime_running(sock) and len(serve_pids(sock)) == 1  # it started the runtime
    assert environ_of(console_pid)["TERM"] == "screen-256color"
    rows = first.rstrip("\n").split("\n")  # an 80x24 window, the footer on its last row
    assert len(rows) == 24 and max(len(row) for row in rows) <= 80 and "E-STOP  s Start" in rows[-1], first
    time.sleep(0.5)  # let the first layout settle before typing

    run_estop_kill_and_reattach(term, term.stuff, {"home": HOME, "down": DOWN, "ctrl_e": CTRL_E},
                                console_pid, sock, command, tmp_path)

def environ_of(pid: int) -> dict[str, str]:
    """The environment process `pid` started with."""
    entries = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return dict(entry.decode().split("=", 1) for entry in entries if b"=" in entry)


@pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux, the outer terminal that shows what screen draws, "
                    "is not installed (.ci/run installs it)")
def _heartbeat_age_s(sock: Path) -> float | None:
    """How old the console's last heartbeat is, as the runtime sees it (None: none yet)."""
    with RuntimeClient(sock, timeout_s=5.0) as client:
        live = client.call("status")["live"]
    return time.monotonic() - live["heartbeat_s"] if live["heartbeat_required"] else None


def test_console_through_a_screen_display_renders_and_takes_ctrl_e(screen: tuple[Screen, Path],
                                                                     tmp_path: Path) -> None:
    """What screen draws, seen from an 80x24 tmux pane attached to the session (`screen -x`):
    box characters intact, colours from the 256 palette, the E-stop badge on its colour,
    even though the operator's terminal says it has 24-bit colour (COLORTERM=truecolor).
    Keys typed there pass screen's own input handling (escape key ctrl+a): ctrl+e trips."""
    term, sock = screen
    term.env["COLORTERM"] = "truecolor"  # as a modern terminal (or SSH with SendEnv) hands on
    command = [*console_command(), "console", "--rig", str(make_test_rig(tmp_path)), "--no-save",
               "--set", "duration_s=60"]
    term.open("first", command, tmp_path)
    term.wait_for("first", lambda s: "IDLE" in s and "tunable live" in s, "the console")
    outer = Tmux(f"mb-outer-{os.getpid()}", {"TERM": "xterm-256color"})
    try:
        outer.open("first", ["screen", "-x", term.name], tmp_path)
        text = outer.wait_for("first", lambda s: "IDLE" in s and "tunable live" in s and "E-STOP  s Start" in s,
                              "the console through screen, down to its footer")
        styled = outer.run("capture-pane", "-e", "-p", "-t", "e2e:first")
        # the console starts nothing while its session has no display: it checks every 0.25 s,
        # so wait until its heartbeat shows it has seen this one attach
        wait_for_screen(lambda: str(_heartbeat_age_s(sock)), lambda age: age != "None" and float(age) < 0.3,
                        "the console's heartbeat once the display attached")
        outer.keys("first", "1", "Home", "Down", "s")
        outer.wait_for("first", lambda s: "RUNNING" in s and "velocity-pi" in s, "the run started at the display")
        outer.keys("first", "C-e")
        outer.wait_for("first", lambda s: "!! TRIPPED !! E-stop pressed" in s, "the E-stop typed at the display")
    finally:
        outer.kill()
    rows = text.rstrip("\n").split("\n")
    assert len(rows) == 24 and all(len(row) <= 80 for row in rows), text
    assert "\u2594" * 20 in text and "\u2581" * 20 in text and "\u258a" in text, text  # the list's frame: ▔ ▁ ▊
    assert "\x00" not in text and "\ufffd" not in text, text
    assert not re.search(r"\x1b\[[0-9;]*[34]8;2;", styled), styled  # no 24-bit colour got through as such
    badge = re.search(r"((?:\x1b\[[0-9;]*m)+) \^E E-STOP", styled)
    assert badge and re.search(r"\x1b\[48;5;\d+m", badge.group(1)), styled  # the badge has its background
