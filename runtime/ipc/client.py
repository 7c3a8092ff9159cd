"""Synchronous client for the runtime's command socket.

Blocking and thread-safe: calls from several threads are serialised on one
connection. No asyncio, stdlib only, so the console can use it from a worker thread.

Only a runtime of the same user is spoken to: after connecting, the listener's uid
(SO_PEERCRED) must be ours, so that a socket planted by another local user (a fake
runtime that would show made-up values and swallow the E-stop) is refused before a
byte is sent. The socket's folder must be ours and 0700 (`check_socket_dir`).
"""

from __future__ import annotations

import itertools
import os
import socket
import stat
import struct
import threading
import time
from enum import Enum
from pathlib import Path
from types import TracebackType
from typing import Any

from runtime.errors import CommandRefused, IpcError
from runtime.ipc.protocol import (
    MAX_LINE_BYTES,
    LineSplitter,
    Reply,
    Request,
    decode_reply,
    default_socket_path,
    encode_request,
)

AF_UNIX_PATH_MAX = 107
"""Longest socket path (bytes) Linux accepts for AF_UNIX."""


class Probe(Enum):
    """What a socket path holds."""

    ABSENT = "absent"          # nothing at the path
    STALE = "stale"            # a socket file nobody listens on
    LIVE = "live"              # something accepts connections
    NOT_SOCKET = "not_socket"  # a file that is not a socket
    DENIED = "denied"          # a socket we may not connect to
    FOREIGN = "foreign"        # something listens, as another user (SO_PEERCRED)


_UCRED = struct.Struct("3i")  # struct ucred: pid, uid, gid


def peer_uid(sock: socket.socket) -> int:
    """The uid of the process at the other end of a connected Unix socket (for a client:
    the one that listens), from the kernel (SO_PEERCRED), not from anything it says."""
    _pid, uid, _gid = _UCRED.unpack(sock.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, _UCRED.size))
    return uid


def foreign_runtime_message(path: Path, uid: int) -> str:
    """Why a runtime of another user is not spoken to, and what to do."""
    return (f"the runtime at {path} runs as uid {uid}, not as you (uid {os.getuid()}): refusing to talk to it "
            "(another user's socket may be a fake runtime that ignores your E-stop); remove it or pick "
            "another path with --attach or MOTIONBENCH_SOCKET")


def check_socket_dir(folder: Path, create: bool = True) -> None:
    """Make sure nobody but us can put or replace anything in the socket's folder.

    Creates the folder 0700 when missing (and `create`); refuses a folder that is a
    symbolic link, not a directory, not ours, or open to others (any group/other bit):
    another local user who made /tmp/motionbench-<uid> first could otherwise plant a fake
    runtime socket or a symlink where the runtime's log is written.

    Raises:
        IpcError: the folder is not safe or not usable; the message says what to do.
    """
    if create and not os.path.lexists(folder):
        try:
            os.makedirs(folder, mode=0o700)
            os.chmod(folder, 0o700)  # makedirs' mode is filtered by the umask
        except FileExistsError:
            pass  # created meanwhile: checked below like any existing folder
        except OSError as exc:
            raise IpcError(f"cannot create the socket directory {folder}: {exc.strerror or exc}") from None
    try:
        info = os.lstat(folder)
    except OSError as exc:
        raise IpcError(f"cannot use the socket directory {folder}: {exc.strerror or exc}") from None
    problem = _socket_dir_problem(info)
    if problem:
        remedy = f"`chmod 700 {folder}`" if problem.startswith("has mode") else "remove it"
        raise IpcError(f"the socket directory {folder} {problem}; it must be a directory of yours "
                       f"(uid {os.getuid()}) with mode 0700, or another user could plant a fake runtime "
                       f"or a symlink in it: {remedy}, or set MOTIONBENCH_SOCKET to a path in such a directory")


def _socket_dir_problem(info: os.stat_result) -> str | None:
    if stat.S_ISLNK(info.st_mode):
        return "is a symbolic link"
    if not stat.S_ISDIR(info.st_mode):
        return "is not a directory"
    if info.st_uid != os.getuid():
        return f"belongs to uid {info.st_uid}, not to you"
    if info.st_mode & 0o077:
        return f"has mode {stat.S_IMODE(info.st_mode):04o}, not 0700"
    return None


def check_path_length(path: Path) -> None:
    """Refuse a socket path too long for AF_UNIX.

    Raises:
        IpcError: the path is longer than `AF_UNIX_PATH_MAX` bytes.
    """
    size = len(os.fsencode(path))
    if size > AF_UNIX_PATH_MAX:
        raise IpcError(f"socket path {path} is {size} bytes; AF_UNIX allows at most {AF_UNIX_PATH_MAX}; "
                       "set MOTIONBENCH_SOCKET to a shorter path")


def probe(path: Path, timeout_s: float = 0.5) -> Probe:
    """Find out whether a runtime listens at a path, without talking to it.

    Args:
        path: the socket path.
        timeout_s: how long to wait for the connection to be accepted.

    Returns:
        What the path holds; a connection that is neither accepted nor refused in
        time counts as LIVE (a listener with a full backlog); a listener running as
        another user is FOREIGN (SO_PEERCRED).
    """
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return Probe.ABSENT
    except OSError:
        return Probe.DENIED
    if not stat.S_ISSOCK(mode):
        return Probe.NOT_SOCKET
    if len(os.fsencode(path)) > AF_UNIX_PATH_MAX:
        return Probe.DENIED
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
        sock.settimeout(timeout_s)
        try:
            sock.connect(os.fspath(path))
        except (ConnectionRefusedError, FileNotFoundError):
            return Probe.STALE
        except PermissionError:
            return Probe.DENIED
        except (TimeoutError, BlockingIOError):
            return Probe.LIVE
        except OSError:
            return Probe.STALE
        return Probe.LIVE if peer_uid(sock) == os.getuid() else Probe.FOREIGN


def listener_uid(path: Path, timeout_s: float = 0.5) -> int | None:
    """The uid of the process listening at a socket path, or None when nothing answers."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
        sock.settimeout(timeout_s)
        try:
            sock.connect(os.fspath(path))
        except OSError:
            return None
        return peer_uid(sock)


def runtime_running(path: Path | None = None) -> bool:
    """Tell whether a runtime accepts connections at a socket path.

    Args:
        path: the socket path; `default_socket_path()` when None.

    Returns:
        True when something accepts connections there. Never raises.
    """
    return probe(default_socket_path() if path is None else Path(path)) is Probe.LIVE


class RuntimeClient:
    """A blocking connection to the runtime's command socket.

    `call` connects on first use and again after the connection was lost, so a
    console can keep polling across a runtime restart.

    Args:
        path: the socket path; `default_socket_path()` when None.
        timeout_s: how long `connect` and each `call` may take.
    """

    def __init__(self, path: Path | None = None, timeout_s: float = 2.0) -> None:
        if timeout_s <= 0:
            raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
        self.path = default_socket_path() if path is None else Path(path)
        self.timeout_s = timeout_s
        self._lock = threading.Lock()
        self._ids = itertools.count(1)
        self._sock: socket.socket | None = None
        self._splitter = LineSplitter()
        self._closing = False

    # ----------------------------------------------------------------- lifecycle

    def connect(self) -> None:
        """Open the connection (a no-op when already open).

        Raises:
            IpcError: no runtime listens at the path, or it may not be reached;
                the message says what to do.
        """
        with self._lock:
            self._connect_locked()

    def _connect_locked(self) -> None:
        if self._sock is not None:
            return
        check_path_length(self.path)
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.settimeout(self.timeout_s)
        try:
            sock.connect(os.fspath(self.path))
        except (FileNotFoundError, ConnectionRefusedError):
            sock.close()
            raise IpcError(f"no runtime at {self.path} (start one with `motionbench serve`)") from None
        except PermissionError:
            sock.close()
            raise IpcError(f"permission denied on {self.path}: the runtime there belongs to another user") from None
        except TimeoutError:
            sock.close()
            raise IpcError(f"the runtime at {self.path} did not accept the connection within "
                           f"{self.timeout_s:g} s (it may be hung)") from None
        except OSError as exc:
            sock.close()
            raise IpcError(f"cannot connect to the runtime at {self.path}: {exc.strerror or exc}") from None
        uid = peer_uid(sock)
        if uid != os.getuid():  # before a byte is sent: not even a status request goes to a stranger
            sock.close()
            raise IpcError(foreign_runtime_message(self.path, uid))
        self._sock = sock
        self._splitter = LineSplitter()
        self._closing = False

    def close(self) -> None:
        """Close the connection; a call waiting on another thread fails with IpcError.

        A later `connect` or `call` opens a new connection.
        """
        sock = self._sock
        if sock is not None:
            self._closing = True
            try:
                sock.shutdown(socket.SHUT_RDWR)  # wakes a thread blocked in recv
            except OSError:
                pass
        with self._lock:
            self._drop_locked()

    def _drop_locked(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    @property
    def connected(self) -> bool:
        """True while a connection is open (it may still turn out to be dead)."""
        return self._sock is not None

    def __enter__(self) -> RuntimeClient:
        self.connect()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "connected" if self.connected else "not connected"
        return f"RuntimeClient({str(self.path)!r}, {state})"

    # ----------------------------------------------------------------- calls

    def call(self, cmd: str, /, **args: Any) -> dict:
        """Send one command and wait for its reply.

        Args:
            cmd: one of `runtime.ipc.protocol.COMMANDS`.
            **args: the command's arguments.

        Returns:
            The reply's result.

        Raises:
            CommandRefused: the runtime refused the command; the message says why.
            IpcError: the command or its arguments are not valid (nothing is sent),
                no runtime is reachable, no reply came within `timeout_s`, or the
                connection was lost; the message says which.
        """
        with self._lock:
            req = Request(next(self._ids), cmd, args)
            line = encode_request(req)
            deadline = time.monotonic() + self.timeout_s
            self._connect_locked()
            self._send_locked(line, cmd)
            reply = self._await_reply_locked(req, deadline)
        if not reply.ok:
            raise CommandRefused(reply.error)
        assert reply.result is not None
        return reply.result

    def _lost(self, cmd: str, why: str) -> IpcError:
        self._drop_locked()
        if self._closing:
            return IpcError(f"{cmd!r} was cut short: the client was closed")
        return IpcError(f"lost the connection to the runtime at {self.path} during {cmd!r}: {why}")

    def _send_locked(self, line: bytes, cmd: str) -> None:
        assert self._sock is not None
        try:
            self._sock.sendall(line)
        except TimeoutError:
            self._drop_locked()  # a partial line may have gone out: the stream is unusable
            raise IpcError(f"could not send {cmd!r} to the runtime at {self.path} within "
                           f"{self.timeout_s:g} s (it is not reading)") from None
        except OSError as exc:
            raise self._lost(cmd, exc.strerror or str(exc)) from None

    def _await_reply_locked(self, req: Request, deadline: float) -> Reply:
        while True:
            for line in self._read_lines_locked(req.cmd, deadline):
                reply = self._parse_locked(line, req.cmd)
                if reply.id == req.id:
                    return reply
                if reply.id is None:
                    raise IpcError(f"the runtime could not read {req.cmd!r}: {reply.error}")
                # otherwise a late reply to an earlier call that timed out: skip it

    def _read_lines_locked(self, cmd: str, deadline: float) -> list[bytes | None]:
        assert self._sock is not None
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise IpcError(f"no reply to {cmd!r} from the runtime at {self.path} within {self.timeout_s:g} s")
        self._sock.settimeout(remaining)
        try:
            data = self._sock.recv(MAX_LINE_BYTES)
        except TimeoutError:
            raise IpcError(f"no reply to {cmd!r} from the runtime at {self.path} "
                           f"within {self.timeout_s:g} s") from None
        except OSError as exc:
            raise self._lost(cmd, exc.strerror or str(exc)) from None
        if not data:
            raise self._lost(cmd, "the runtime closed it (it may have stopped or crashed)")
        lines = self._splitter.feed(data)
        if self._splitter.overflowing:
            lines.append(None)  # fail now rather than read a runaway line to its end
        return lines

    def _parse_locked(self, line: bytes | None, cmd: str) -> Reply:
        try:
            if line is None:
                raise IpcError(f"bad reply: longer than {MAX_LINE_BYTES} bytes")
            return decode_reply(line)
        except IpcError as exc:
            self._drop_locked()  # the runtime speaks another protocol: do not trust the stream
            raise IpcError(f"the runtime at {self.path} sent a reply to {cmd!r} this client cannot read: "
                           f"{exc}") from None
