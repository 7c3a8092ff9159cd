"""Quitting hands the terminal back clean: no answer to the console's presence queries
(ESC[6n, console.presence) is left in the terminal's input for the shell, where it was
read as typed text (`^[[10;9R` on the prompt, and `;9R` in front of the next command:
seen over SSH in GNU screen)."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest

from tests.console.conftest import RuntimeProcess
from tests.console.pty_terminal import FakeTerminal
from tests.console.terminal import console_command, console_env

pytestmark = [pytest.mark.slow, pytest.mark.rt]

LEFTOVER = ("import os, sys, time, tty\n"
            "tty.setcbreak(0)  # a pending partial line becomes readable\n"
            "time.sleep(1.0)  # an answer still on its way arrives\n"
            "os.set_blocking(0, False)\n"
            "try:\n    data = os.read(0, 4096)\nexcept BlockingIOError:\n    data = b''\n"
            "open(sys.argv[1], 'w').write(repr(data))\n")
"""What the shell would read after the console: the terminal's input left over."""


LINK_DELAY_S = 0.1
"""How late the terminal answers: an SSH link and a multiplexer between (within the 0.3 s
the console allows an answer, so the operator counts as present)."""


def test_quitting_leaves_no_terminal_answer_for_the_shell(runtime: RuntimeProcess, tmp_path: Path) -> None:
    env, _ = console_env(tmp_path, term="xterm-256color")
    env = {key: value for key, value in os.environ.items() if key not in ("TMUX", "TMUX_PANE", "STY")} | env
    console = " ".join([*console_command(), "console", "--attach", str(runtime.socket), "--no-save"])
    out = tmp_path / "leftover.txt"
    terminal = FakeTerminal(["sh", "-c", f"{console}; exec {sys.executable} -c \"$0\" {out}", LEFTOVER], env, tmp_path,
                            answer_delay_s=LINK_DELAY_S)
    try:
        deadline = time.monotonic() + 120
        while terminal.answers < 10:  # the console is up and asking (every 0.05 s)
            assert time.monotonic() < deadline and terminal.proc.poll() is None, "the console never asked"
            time.sleep(0.1)
        terminal.type("q")
        terminal.proc.wait(60)
        assert out.read_text() == "b''"
    finally:
        terminal.close()
