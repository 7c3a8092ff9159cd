"""A fake operator's terminal on a real pty: it runs a command (the console, or a tmux
client), drains what it draws, answers its cursor position queries (ESC[6n) as every
terminal does, and can "stop reading", as a frozen SSH client or a suspended laptop."""

from __future__ import annotations

import fcntl
import os
import pty
import select
import struct
import subprocess
import termios
import threading
from pathlib import Path

CPR_QUERY = b"\x1b[6n"
CPR_ANSWER = b"\x1b[1;1R"


def _controlling_tty() -> None:
    """In the child, after setsid: the pty on stdin becomes its controlling terminal."""
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)


class FakeTerminal:
    """`command` on a new pty of `rows` x `cols`, with a reader thread.

    Attributes:
        answers: how many queries it has answered.
        output: everything read so far (bytes, escape sequences and all).
    """

    def __init__(self, command: list[str], env: dict[str, str], cwd: Path, rows: int = 24, cols: int = 80) -> None:
        self._master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        try:
            self.proc = subprocess.Popen(command, stdin=slave, stdout=slave, stderr=slave, env=env, cwd=cwd,
                                         start_new_session=True, preexec_fn=_controlling_tty, close_fds=True)
        except BaseException:
            os.close(self._master)
            raise
        finally:
            os.close(slave)
        self.answers = 0
        self.output = bytearray()
        self._reading = threading.Event()
        self._reading.set()
        self._closed = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._read, name="fake-terminal", daemon=True)
        self._thread.start()

    def type(self, data: str) -> None:
        """Keys, as the terminal sends them."""
        os.write(self._master, data.encode())

    def stop_reading(self) -> None:
        """From now on nothing is read and nothing answered (the process is left running)."""
        self._reading.clear()

    def text(self) -> str:
        with self._lock:
            return self.output.decode("utf-8", "replace")

    def _read(self) -> None:
        # the operator's terminal runs on another machine, which the test's load does not slow
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), -10)
        except OSError:
            pass
        tail = b""
        while not self._closed.is_set():
            if not self._reading.is_set():
                self._closed.wait(0.1)
                continue
            ready, _, _ = select.select([self._master], [], [], 0.1)
            if not ready or not self._reading.is_set():
                continue
            try:
                data = os.read(self._master, 65536)
            except OSError:  # the command has gone (EIO on the master)
                return
            with self._lock:
                self.output += data
            seen = tail + data
            for _ in range(seen.count(CPR_QUERY)):
                os.write(self._master, CPR_ANSWER)
                self.answers += 1
            tail = seen[-(len(CPR_QUERY) - 1):]  # a query split over two reads

    def close(self) -> None:
        """Kill the command (its whole session) and close the pty; safe to call twice."""
        self._closed.set()
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, 9)
            except ProcessLookupError:
                pass
        self.proc.wait(10)
        self._thread.join(5)
        try:
            os.close(self._master)
        except OSError:
            pass
