"""A fake operator's terminal on a real pty: it runs a command (the console, or a tmux
client), drains what it draws, answers its cursor position queries (ESC[6n) as every
terminal does, and can "stop reading", as a frozen SSH client or a suspended laptop.

The draining and answering run in a process of their own (`RELAY`) at normal priority,
as sshd relays a real operator's terminal on the bench: a thread of the test's process
would share its interpreter lock with the test's status polls, and a loaded machine
would hold the answers up behind them, which no real terminal does. Stopping it
(SIGSTOP) is the frozen client: nothing is read, nothing answered."""

from __future__ import annotations

import fcntl
import os
import pty
import signal
import struct
import subprocess
import sys
import termios
from pathlib import Path

CPR_QUERY = b"\x1b[6n"
CPR_ANSWER = b"\x1b[1;1R"

RELAY = r"""
import os, sys, time
master, answers, delay_s = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
os.setpriority(os.PRIO_PROCESS, 0, 0)  # sshd's priority: a normal process
os.set_blocking(answers, False)
query, answer, tail = %r, %r, b""
while True:
    try:
        data = os.read(master, 65536)
    except OSError:  # EIO: the command has gone
        break
    if not data:
        break
    seen = tail + data
    count = seen.count(query)
    if count and delay_s:
        time.sleep(delay_s)  # a slow link: the answer comes that much later
    for _ in range(count):
        os.write(master, answer)
    if count:
        try:
            os.write(answers, b"." * count)  # one byte per answer, for the test to count
        except BlockingIOError:  # nobody counting: the answers matter, not the tally
            pass
    tail = seen[-(len(query) - 1):]  # a query split over two reads
""" % (CPR_QUERY, CPR_ANSWER)
"""The terminal's side of the pty, run as `python -c RELAY master_fd answers_fd`."""


def _controlling_tty() -> None:
    """In the child, after setsid: the pty on stdin becomes its controlling terminal."""
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)


class FakeTerminal:
    """`command` on a new pty of `rows` x `cols`, drained and answered by a relay process."""

    def __init__(self, command: list[str], env: dict[str, str], cwd: Path, rows: int = 24, cols: int = 80,
                 answer_delay_s: float = 0.0) -> None:
        self._master, slave = pty.openpty()
        self._answers_read, answers_write = os.pipe()
        os.set_blocking(self._answers_read, False)
        self._answers = 0
        self.relay: subprocess.Popen | None = None
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        try:
            self.relay = subprocess.Popen([sys.executable, "-I", "-S", "-c", RELAY, str(self._master),
                                           str(answers_write), str(answer_delay_s)],
                                          pass_fds=(self._master, answers_write))
            self.proc = subprocess.Popen(command, stdin=slave, stdout=slave, stderr=slave, env=env, cwd=cwd,
                                         start_new_session=True, preexec_fn=_controlling_tty, close_fds=True)
        except BaseException:
            self._kill_relay()
            self._close_fds()
            raise
        finally:
            os.close(slave)
            os.close(answers_write)

    @property
    def answers(self) -> int:
        """How many queries the terminal has answered so far."""
        try:
            while chunk := os.read(self._answers_read, 65536):
                self._answers += len(chunk)
        except BlockingIOError:
            pass
        return self._answers

    def type(self, data: str) -> None:
        """Keys, as the terminal sends them."""
        os.write(self._master, data.encode())

    def stop_reading(self) -> None:
        """From now on nothing is read and nothing answered (the command is left running)."""
        assert self.relay is not None
        self.relay.send_signal(signal.SIGSTOP)

    def close(self) -> None:
        """Kill the command (its whole session) and the relay, close the pty; safe to call twice."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.proc.wait(10)
        self._kill_relay()
        self._close_fds()

    def _kill_relay(self) -> None:
        if self.relay is not None and self.relay.poll() is None:
            self.relay.kill()  # SIGKILL ends a stopped process too
        if self.relay is not None:
            self.relay.wait(10)

    def _close_fds(self) -> None:
        for fd in (self._master, self._answers_read):
            try:
                os.close(fd)
            except OSError:
                pass
