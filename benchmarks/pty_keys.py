"""Keypress-to-screen latency on a real pty, for bench_console.py: a program on a new pty
of a given size, a reader thread that keeps everything it draws (answering the cursor
position queries a terminal answers), and the time from writing a key to the arrival of
the bytes that answer it. Floors: a bare Textual app, and a raw echo of the pty."""

from __future__ import annotations

import fcntl
import os
import pty
import random
import select
import struct
import subprocess
import sys
import termios
import threading
import time
from pathlib import Path

CPR_QUERY, CPR_ANSWER = b"\x1b[6n", b"\x1b[1;1R"

ANSWER_TIMEOUT_S = 5.0
"""A key whose answer has not arrived by then is counted as not answered (said in the table)."""

BARE_TEXTUAL = r"""
from textual.app import App
from textual.widgets import Static

class Bare(App):
    # the floor: a key changes one label, nothing else happens
    BINDINGS = [("p", "press", "press"), ("q", "quit", "quit")]
    presses = 0
    def compose(self):
        yield Static("ready", id="label")
    def action_press(self):
        self.presses += 1
        self.query_one(Static).update(f"pressed {self.presses}")

Bare().run()
"""

ECHO = r"""
import os, sys, tty
tty.setraw(0)
os.write(1, b"ready")
while True:
    data = os.read(0, 64)
    if not data or b"\x03" in data:
        break
    os.write(1, data)
"""


def _controlling_tty() -> None:
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)


class PtyProgram:
    """`command` on a new pty of `rows` x `cols`; `output` holds what it has written."""

    def __init__(self, command: list[str], env: dict[str, str], cwd: Path, rows: int = 24, cols: int = 80) -> None:
        self._master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        try:
            self.proc = subprocess.Popen(command, stdin=slave, stdout=slave, stderr=slave, env=env, cwd=cwd,
                                         start_new_session=True, preexec_fn=_controlling_tty, close_fds=True)
        finally:
            os.close(slave)
        self.output = bytearray()
        self.arrived = threading.Condition()
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._read, name="pty-reader", daemon=True)
        self._thread.start()

    def __enter__(self) -> PtyProgram:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def type(self, data: bytes) -> int:
        """Write keys; returns the output offset at that moment (answers come after it)."""
        with self.arrived:
            offset = len(self.output)
        os.write(self._master, data)
        return offset

    def wait_for(self, marker: bytes, timeout_s: float, after: int = 0) -> float | None:
        """Until `marker` is in the output after offset `after`: monotonic time it came, or
        None at the timeout."""
        deadline = time.monotonic() + timeout_s
        with self.arrived:
            while self.output.find(marker, after) < 0:
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    return None
                self.arrived.wait(left)
            return time.monotonic()

    def _read(self) -> None:
        tail = b""
        while not self._closed.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.1)
            if not ready:
                continue
            try:
                data = os.read(self._master, 65536)
            except OSError:  # the program has gone
                return
            seen = tail + data
            for _ in range(seen.count(CPR_QUERY)):
                os.write(self._master, CPR_ANSWER)
            tail = seen[-(len(CPR_QUERY) - 1):]
            with self.arrived:
                self.output += data
                self.arrived.notify_all()

    def close(self) -> None:
        self._closed.set()
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, 15)
                self.proc.wait(10)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                os.killpg(self.proc.pid, 9)
        self.proc.wait(10)
        self._thread.join(5)
        os.close(self._master)


def key_latencies(term: PtyProgram, keys: list[bytes], answers: list[bytes]) -> list[float]:
    """Seconds from each key to its answer, keys 0.2-0.5 s apart (an operator's pace, not
    in phase with the console's 10 Hz status); unanswered keys are left out."""
    latencies = []
    rng = random.Random(13)
    for key, answer in zip(keys, answers):
        time.sleep(rng.uniform(0.2, 0.5))
        offset = term.type(key)
        sent = time.monotonic()
        came = term.wait_for(answer, ANSWER_TIMEOUT_S, after=offset)
        if came is not None:
            latencies.append(came - sent)
    return latencies


def bare_textual_keys(folder: Path, presses: int) -> list[float]:
    env = {**os.environ, "TERM": "xterm-256color", "LANG": "C.UTF-8"}
    with PtyProgram([sys.executable, "-c", BARE_TEXTUAL], env, folder) as term:
        term.wait_for(b"ready", 120)
        return key_latencies(term, [b"p"] * presses, [f"pressed {i + 1}".encode() for i in range(presses)])


def echo_keys(folder: Path, presses: int) -> list[float]:
    with PtyProgram([sys.executable, "-c", ECHO], dict(os.environ), folder) as term:
        term.wait_for(b"ready", 60)
        keys = [bytes([0x61 + i % 26]) * 3 for i in range(presses)]  # three letters: unique enough per press
        return key_latencies(term, keys, keys)
