"""The console's link to the runtime: attach or spawn, heartbeat, status polling, commands.

Three connections on purpose, each a `runtime.ipc.client.RuntimeClient`:

- the heartbeat thread keeps the console's session alive (every `heartbeat_period_s`)
  and is never held up by a slow command or a busy UI; it sends only while the
  operator is present (`presence`: the terminal answers, see console.presence);
- the status thread polls `status` at the console's refresh rate and hands each reply
  to a callback (the app posts it as a replaceable message);
- commands (start, stop, tune...) go in order, one at a time, on their own connection;
- the E-stop has a connection and a thread of its own, so that it never waits behind a
  slow command (a viewer connection can take seconds); commands submitted after an
  E-stop are sent only once the E-stop has been answered, so "E-stop, then reset" is
  never reordered.

`submit` is the console's one catch-all boundary for commands: whatever goes wrong
comes back to the caller as a `CommandOutcome` with a message, never as a traceback.

If the console dies, the heartbeats stop and the runtime applies its rig's
`on_console_loss` policy; the console never enforces safety itself.
"""

from __future__ import annotations

import errno
import os
import stat
import subprocess
from concurrent.futures import ThreadPoolExecutor
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from runtime.errors import CommandRefused, IpcError
from runtime.ipc.client import Probe, RuntimeClient, check_socket_dir, foreign_runtime_message, listener_uid, probe
from runtime.ipc.priority import raise_heartbeat_thread
from runtime.ipc.protocol import default_socket_path

HEARTBEAT_PERIOD_S = 0.05
"""Between heartbeats, on a steady schedule; the default rig times the console out after
0.5 s, so a heartbeat may be up to 0.45 s late (a starved moment, a slow reply) and the
run goes on."""

STARVED_LATE_S = 0.2
"""A heartbeat going out this late (s) was held up by the machine, whatever the operator did."""

REFRESH_PERIOD_S = 0.1
"""Between status polls (10 Hz): the plots' sample period."""


class ConsoleError(Exception):
    """Root of the console's own errors; the message is for the person at the bench."""


@dataclass(frozen=True)
class Attached:
    """Where the console is attached and whether it started that runtime.

    Attributes:
        socket_path: the runtime's command socket.
        spawned_pid: pid of the `motionbench serve` this console started, else None.
        log_path: where that runtime writes its output, else None.
    """

    socket_path: Path
    spawned_pid: int | None = None
    log_path: Path | None = None


def attach_or_spawn(socket_path: Path | None, rig: str, spawn: bool = True,
                    timeout_s: float = 30.0) -> Attached:
    """Find a runtime at `socket_path`, or start one there (detached) when allowed.

    Args:
        socket_path: the socket; `default_socket_path()` when None.
        rig: the rig a spawned runtime drives (file or name).
        spawn: start a runtime when none answers; False for `--attach`.
        timeout_s: how long a spawned runtime may take to listen.

    Returns:
        Where the console attaches.

    Raises:
        ConsoleError: nothing answers and `spawn` is False, the path is not usable,
            or the spawned runtime did not come up (its log is named).
    """
    path = Path(socket_path) if socket_path is not None else default_socket_path()
    found = probe(path)
    if found is Probe.FOREIGN:  # a socket planted by another user: never attach, never send the E-stop there
        raise ConsoleError(foreign_runtime_message(path, listener_uid(path) or -1))
    if found is Probe.LIVE:
        return Attached(path)
    if found in (Probe.NOT_SOCKET, Probe.DENIED):
        raise ConsoleError(f"{path} is {'not a socket' if found is Probe.NOT_SOCKET else 'not ours'}; "
                           "pick another path with --attach or MOTIONBENCH_SOCKET")
    if not spawn:
        raise ConsoleError(f"no runtime answers at {path}; start one with `motionbench serve --socket {path}` "
                           "or run `motionbench console` without --attach to start one")
    return _spawn(path, rig, timeout_s)


def _spawn(path: Path, rig: str, timeout_s: float) -> Attached:
    """Start `motionbench serve` in its own session: it outlives the console and SSH.

    The socket's folder must be ours and 0700 before anything is written in it, and the
    log is opened without following a symbolic link: a folder another user made first
    (/tmp/motionbench-<uid>) could otherwise point the log at any file of ours.
    """
    try:
        check_socket_dir(path.parent)
    except IpcError as exc:
        raise ConsoleError(str(exc)) from None
    log_path = path.with_suffix(".log")
    log_fd = _open_log(log_path)
    try:
        proc = subprocess.Popen([sys.executable, "-m", "runtime", "serve", "--rig", rig, "--socket", str(path)],
                                stdin=subprocess.DEVNULL, stdout=log_fd, stderr=subprocess.STDOUT,
                                start_new_session=True, close_fds=True)
    finally:
        os.close(log_fd)
    deadline = time.monotonic() + timeout_s
    while (found := probe(path)) is not Probe.LIVE:
        if found is Probe.FOREIGN:
            raise ConsoleError(foreign_runtime_message(path, listener_uid(path) or -1))
        if proc.poll() is not None:
            raise ConsoleError(f"the runtime exited with code {proc.returncode} before listening; "
                               f"see {log_path}")
        if time.monotonic() > deadline:
            raise ConsoleError(f"the runtime did not listen at {path} within {timeout_s:g} s; see {log_path}")
        time.sleep(0.05)
    return Attached(path, proc.pid, log_path)


def _open_log(log_path: Path) -> int:
    """The runtime's log, appended to: created 0600, never through a symbolic link, and
    only a regular file of ours."""
    flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK
    try:
        fd = os.open(log_path, flags, 0o600)
    except OSError as exc:
        why = "it is a symbolic link" if exc.errno == errno.ELOOP else exc.strerror or str(exc)
        raise ConsoleError(f"cannot open the runtime's log {log_path}: {why}; remove it, or pick another "
                           "socket path with --attach or MOTIONBENCH_SOCKET") from None
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode) or info.st_uid != os.getuid():
        os.close(fd)
        raise ConsoleError(f"the runtime's log {log_path} is not a regular file of yours; remove it, or pick "
                           "another socket path with --attach or MOTIONBENCH_SOCKET")
    os.set_blocking(fd, True)
    return fd


@dataclass(frozen=True)
class CommandOutcome:
    """How a command ended: its result, or why it failed (for the screen)."""

    cmd: str
    args: dict[str, Any]
    result: dict[str, Any] | None = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


class Link:
    """The console's connections to one runtime.

    Args:
        socket_path: the runtime's socket.
        on_status: called in the status thread with each status reply, or with an
            `IpcError` when the runtime cannot be reached (the poll goes on).
        refresh_period_s: between status polls.
        heartbeat_period_s: between heartbeats.
        client_name: sent with each heartbeat.
        presence: says why the operator is absent (no heartbeat then), or None when present
            (console.presence.OperatorPresence.absence); None: always present (no terminal).
    """

    def __init__(self, socket_path: Path, on_status: Callable[[dict[str, Any] | IpcError], None],
                 refresh_period_s: float = REFRESH_PERIOD_S, heartbeat_period_s: float = HEARTBEAT_PERIOD_S,
                 client_name: str = f"console-{os.getpid()}",
                 presence: Callable[[], str | None] | None = None) -> None:
        self.socket_path = socket_path
        self.on_status = on_status
        self.refresh_period_s = refresh_period_s
        self.heartbeat_period_s = heartbeat_period_s
        self.client_name = client_name
        self._commands = RuntimeClient(socket_path, timeout_s=10.0)
        self._estopper = RuntimeClient(socket_path, timeout_s=2.0)
        self._command_thread = ThreadPoolExecutor(1, thread_name_prefix="console-command")
        # the Tune preview's analyses take seconds: their own connection and thread, so that
        # neither a `set` behind one nor the E-stop ever waits for them
        self._analyzer = RuntimeClient(socket_path, timeout_s=35.0)
        self._analysis_thread = ThreadPoolExecutor(1, thread_name_prefix="console-analysis")
        self._estop_thread = ThreadPoolExecutor(1, thread_name_prefix="console-estop")
        self._estop_answered = threading.Event()
        self._estop_answered.set()
        self._poller = RuntimeClient(socket_path, timeout_s=2.0)
        self._beater = RuntimeClient(socket_path, timeout_s=1.0)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.heartbeat_error: str | None = None
        self.presence = presence
        self.withheld: str | None = None  # why heartbeats are held back now, in words
        self.starved: str | None = None  # the last time the heartbeat thread itself was held up, in words

    def start(self) -> None:
        """Start the heartbeat and status threads (daemons: they die with the console)."""
        for name, target in (("heartbeat", self._beat), ("status", self._poll)):
            thread = threading.Thread(target=target, name=f"console-{name}", daemon=True)
            thread.start()
            self._threads.append(thread)

    def close(self) -> None:
        """Stop the threads and close the connections; the runtime keeps running."""
        self._stop.set()
        for client in (self._commands, self._estopper, self._poller, self._beater, self._analyzer):
            client.close()
        self._command_thread.shutdown(wait=False, cancel_futures=True)
        self._analysis_thread.shutdown(wait=False, cancel_futures=True)
        self._estop_thread.shutdown(wait=False, cancel_futures=True)
        for thread in self._threads:
            thread.join(2.0)

    def submit(self, cmd: str, args: dict[str, Any], done: Callable[[CommandOutcome], None]) -> None:
        """Send a command in the background; `done` gets its outcome in a link thread.

        `estop` goes at once on its own connection; `analyze` (the Tune preview) on another;
        other commands go in order.
        """
        if cmd == "estop":
            self._estop_answered.clear()
            self._estop_thread.submit(self._run, self._estopper, cmd, args, done)
        elif cmd == "analyze":
            self._analysis_thread.submit(self._run, self._analyzer, cmd, args, done)
        else:
            self._command_thread.submit(self._run, self._commands, cmd, args, done)

    def _run(self, client: RuntimeClient, cmd: str, args: dict[str, Any],
             done: Callable[[CommandOutcome], None]) -> None:
        if cmd != "estop":
            self._estop_answered.wait(client.timeout_s)
        try:
            outcome = CommandOutcome(cmd, args, result=client.call(cmd, **args))
        except CommandRefused as exc:
            outcome = CommandOutcome(cmd, args, error=f"{cmd} refused by the runtime: {exc}")
        except IpcError as exc:
            outcome = CommandOutcome(cmd, args, error=f"{cmd} not delivered: {exc}")
        except Exception as exc:  # noqa: BLE001 - the console's one catch-all boundary
            outcome = CommandOutcome(cmd, args, error=f"{cmd} failed in the console: {exc!r}")
        finally:
            if cmd == "estop":
                self._estop_answered.set()
        done(outcome)

    def _beat(self) -> None:
        raise_heartbeat_thread()  # a loaded machine must not starve the heartbeat (runtime.ipc.priority)
        due_s = time.monotonic()
        while not self._stop.is_set():
            self.withheld = self.presence() if self.presence is not None else None
            if self.withheld is None:
                self._send_heartbeat()
            due_s += self.heartbeat_period_s
            late_s = time.monotonic() - due_s
            if late_s > STARVED_LATE_S:  # a late wake or a slow reply: say so, a trip may follow
                self.starved = (f"the console's heartbeat fell {late_s:.2f} s behind (a busy machine): "
                                "a heartbeat trip now would be starvation, not an absent operator")
            # a steady schedule: a slow reply delays this heartbeat, not the period after it too
            due_s = max(due_s, time.monotonic())
            self._stop.wait(due_s - time.monotonic())

    def _send_heartbeat(self) -> None:
        try:
            self._beater.call("heartbeat", client=self.client_name)
            self.heartbeat_error = None
        except (IpcError, CommandRefused) as exc:
            self.heartbeat_error = str(exc)

    def _poll(self) -> None:
        next_at = time.monotonic()
        while not self._stop.is_set():
            try:
                reply: dict[str, Any] | IpcError = self._poller.call("status")
            except (IpcError, CommandRefused) as exc:
                reply = exc if isinstance(exc, IpcError) else IpcError(str(exc))
            if not self._stop.is_set():
                self.on_status(reply)
            next_at = max(next_at + self.refresh_period_s, time.monotonic())  # steady rate, no catch-up burst
            self._stop.wait(next_at - time.monotonic())
