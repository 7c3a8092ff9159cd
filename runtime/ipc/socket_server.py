"""The runtime's command socket: an asyncio Unix-socket server.

Each connection is served by its own task; its requests are answered one at a
time, in order. A handler turns a `Request` into a result dict. Raising
`CommandRefused` refuses the command with its message; any other exception is
logged and answered with "internal error: ...", and the server keeps serving.

Only one runtime may serve a path: `start` takes an exclusive lock on
``<path>.lock`` (held until `stop` or process exit) and also refuses to start when
something already accepts connections on the path.

Only the user the server runs as is served: the socket is 0600 in a folder of ours with
mode 0700 (`check_socket_dir`), and a connection whose peer has another uid
(SO_PEERCRED, root included) gets one refusal line and is closed before any request
is read.
"""

from __future__ import annotations

import asyncio
import errno
import fcntl
import inspect
import itertools
import logging
import os
import socket
from dataclasses import dataclass
from pathlib import Path
from typing import Awaitable, Callable, Union

from runtime.errors import CommandRefused, IpcError
from runtime.ipc.client import (
    AF_UNIX_PATH_MAX,
    Probe,
    check_path_length,
    check_socket_dir,
    listener_uid,
    peer_uid,
    probe,
)
from runtime.ipc.protocol import (
    MAX_LINE_BYTES,
    LineSplitter,
    Reply,
    Request,
    decode_request,
    encode_reply,
)

log = logging.getLogger(__name__)

Handler = Callable[[Request], Union[Awaitable[dict], dict]]
"""Turns a request into its result dict (None counts as {}); may be a coroutine function.

A plain function runs on the event loop, so it must return quickly.
"""

LISTEN_BACKLOG = 64

MAX_ERROR_CHARS = 8000
"""Error messages longer than this are cut, so that every reply fits in one line."""


@dataclass
class _Connection:
    conn_id: str
    writer: asyncio.StreamWriter
    task: asyncio.Task | None
    client: str | None = None  # the name given in the last accepted heartbeat

    @property
    def client_id(self) -> str:
        return self.client or self.conn_id


def _unlink_quietly(path: Path) -> None:
    try:
        os.unlink(path)
    except FileNotFoundError:
        pass


def _error_reply(req_id: int | None, message: str) -> Reply:
    if len(message) > MAX_ERROR_CHARS:
        message = message[: MAX_ERROR_CHARS - 15] + " ... (cut)"
    return Reply(req_id, False, error=message)


class CommandServer:
    """Serve commands on a Unix socket to any number of concurrent clients.

    Args:
        path: the socket path.
        handler: answers each valid request (see `Handler`).
        on_disconnect: called when a client's connection drops (see the attribute).

    Attributes:
        path: the socket path.
        on_disconnect: called with the client id when a client's connection drops,
            but not when `stop` closes it. The client id is the ``client`` name of
            the connection's last successful heartbeat, or ``conn-<n>`` when it sent
            none. Exceptions it raises are logged.
    """

    def __init__(self, path: Path, handler: Handler, *,
                 on_disconnect: Callable[[str], None] | None = None) -> None:
        self.path = Path(path)
        self.on_disconnect = on_disconnect
        self._handler = handler
        self._server: asyncio.AbstractServer | None = None
        self._conns: dict[str, _Connection] = {}
        self._ids = itertools.count(1)
        self._lock_fd: int | None = None
        self._inode: tuple[int, int] | None = None
        self._stopping = False

    # ----------------------------------------------------------------- state

    @property
    def clients(self) -> int:
        """How many clients are connected now."""
        return len(self._conns)

    @property
    def serving(self) -> bool:
        """True between a successful `start` and `stop`."""
        return self._server is not None

    @property
    def lock_path(self) -> Path:
        """The lock file that keeps a second runtime off this path."""
        return self.path.with_name(self.path.name + ".lock")

    # ----------------------------------------------------------------- start / stop

    async def start(self) -> None:
        """Take the path and start accepting clients.

        Creates the socket's directory (mode 0o700) if missing, refuses one that is
        not ours or open to others, removes a stale socket file, and binds the socket
        owner-only (0o600); the socket file appears only once it accepts connections.

        Raises:
            IpcError: a runtime is already running at the path, the path is not a
                socket, is too long, or its directory is not safe or not usable.
        """
        if self._server is not None:
            raise IpcError(f"this server is already serving at {self.path}")
        check_path_length(self.path)
        self._prepare_dir()
        self._take_lock()
        try:
            self._clear_path()
            sock = self._bind()
            try:
                self._server = await asyncio.start_unix_server(self._serve_client, sock=sock,
                                                               backlog=LISTEN_BACKLOG)
            except BaseException:
                sock.close()
                self._remove_socket_file()
                raise
        except BaseException:
            self._release_lock()
            raise
        self._stopping = False
        log.info("runtime command socket listening at %s", self.path)

    async def stop(self) -> None:
        """Close every client, stop listening and remove the socket file.

        Safe to call more than once, or when `start` failed.
        """
        server, self._server = self._server, None
        if server is None:
            return
        self._stopping = True
        server.close()
        tasks = [conn.task for conn in self._conns.values() if conn.task is not None]
        for conn in list(self._conns.values()):
            conn.writer.close()
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        await server.wait_closed()
        self._remove_socket_file()
        self._release_lock()
        log.info("runtime command socket at %s closed", self.path)

    async def __aenter__(self) -> CommandServer:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    # ----------------------------------------------------------------- path handling

    def _prepare_dir(self) -> None:
        check_socket_dir(self.path.parent)

    def _take_lock(self) -> None:
        flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
        try:
            fd = os.open(self.lock_path, flags, 0o600)
        except OSError as exc:
            raise IpcError(f"cannot open the lock file {self.lock_path}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            os.close(fd)
            pid = f" (pid {owner})" if owner.isdigit() else ""
            raise IpcError(f"a runtime is already running at {self.path}{pid}; stop it first") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._lock_fd = fd

    def _release_lock(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # the lock file stays: removing it would race
            self._lock_fd = None

    def _clear_path(self) -> None:
        found = probe(self.path)
        if found is Probe.LIVE:
            raise IpcError(f"a runtime is already running at {self.path}; stop it first")
        if found is Probe.NOT_SOCKET:
            raise IpcError(f"{self.path} exists and is not a socket; remove it or set MOTIONBENCH_SOCKET elsewhere")
        if found is Probe.FOREIGN:
            raise IpcError(f"a runtime of another user (uid {listener_uid(self.path)}) listens at {self.path}; "
                           "set MOTIONBENCH_SOCKET to a path in a directory of yours")
        if found is Probe.DENIED:
            raise IpcError(f"{self.path} exists and may not be used by you; remove it or set "
                           "MOTIONBENCH_SOCKET elsewhere")
        if found is Probe.STALE:
            log.info("removing stale socket %s", self.path)
            _unlink_quietly(self.path)

    def _bind(self) -> socket.socket:
        """Bind, make owner-only and listen under a temporary name, then rename into place.

        So the socket file appears only once it accepts connections (a client that
        waits for the file never sees it refuse) and never with looser permissions.
        """
        temp = self.path.with_name(f".mb{os.getpid():x}")
        if len(os.fsencode(temp)) > AF_UNIX_PATH_MAX:
            temp = self.path  # no room for the temporary name: bind in place
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            if temp != self.path:
                _unlink_quietly(temp)  # left over by a crashed runtime that had our pid
            sock.bind(os.fspath(temp))
            os.chmod(temp, 0o600)  # before listen(): nobody can connect until then
            sock.listen(LISTEN_BACKLOG)
            if temp != self.path:
                os.rename(temp, self.path)
            info = os.stat(self.path)
        except OSError as exc:
            sock.close()
            if temp != self.path:
                _unlink_quietly(temp)
            if exc.errno == errno.EADDRINUSE:  # another runtime bound it between probe and bind
                raise IpcError(f"a runtime is already running at {self.path}; stop it first") from None
            raise IpcError(f"cannot bind the socket {self.path}: {exc.strerror or exc}") from None
        self._inode = (info.st_dev, info.st_ino)
        return sock

    def _remove_socket_file(self) -> None:
        """Remove the socket file, unless it is no longer the one this server bound."""
        try:
            info = os.stat(self.path)
            if (info.st_dev, info.st_ino) == self._inode:
                os.unlink(self.path)
        except FileNotFoundError:
            pass
        self._inode = None

    # ----------------------------------------------------------------- connections

    async def _serve_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if not await self._same_user(writer):
            return
        conn = _Connection(f"conn-{next(self._ids)}", writer, asyncio.current_task())
        self._conns[conn.conn_id] = conn
        log.debug("client %s connected", conn.conn_id)
        try:
            await self._converse(conn, reader)
        except (ConnectionError, OSError) as exc:
            log.debug("client %s: connection error %s", conn.client_id, exc)
        except asyncio.CancelledError:
            if not self._stopping:
                raise
            # cancelled by stop(): end as a finished task, since asyncio's stream callback
            # asks a cancelled one for its exception and prints a traceback at every exit
        finally:
            self._conns.pop(conn.conn_id, None)
            writer.close()
            if not self._stopping:
                self._notify_disconnect(conn.client_id)

    async def _same_user(self, writer: asyncio.StreamWriter) -> bool:
        """Serve only our own uid; anyone else gets one refusal line, and the door."""
        try:
            uid = peer_uid(writer.get_extra_info("socket"))
        except OSError:
            uid = -1
        if uid == os.getuid():
            return True
        log.warning("refused a connection from uid %s on %s", uid, self.path)
        try:
            writer.write(encode_reply(_error_reply(
                None, f"refused: this runtime serves only its own user (uid {os.getuid()}); you are uid {uid}")))
            await writer.drain()
        except (ConnectionError, OSError):
            pass
        finally:
            writer.close()
        return False

    async def _converse(self, conn: _Connection, reader: asyncio.StreamReader) -> None:
        splitter = LineSplitter()
        while True:
            data = await reader.read(MAX_LINE_BYTES)
            if not data:
                return
            for line in splitter.feed(data):
                out = await self._answer(line, conn)
                if out is not None:
                    conn.writer.write(out)
                    await conn.writer.drain()

    def _notify_disconnect(self, client_id: str) -> None:
        log.debug("client %s disconnected", client_id)
        if self.on_disconnect is None:
            return
        try:
            self.on_disconnect(client_id)
        except Exception:
            log.exception("on_disconnect(%r) failed", client_id)

    # ----------------------------------------------------------------- requests

    async def _answer(self, line: bytes | None, conn: _Connection) -> bytes | None:
        """The encoded reply to one line, or None for a blank line (ignored)."""
        if line is None:
            reply = _error_reply(None, f"bad request: line is longer than {MAX_LINE_BYTES} bytes")
        elif not line.strip():
            return None
        else:
            try:
                req = decode_request(line)
            except IpcError as exc:
                log.info("client %s sent a malformed line: %s", conn.client_id, exc)
                reply = _error_reply(None, str(exc))
            else:
                reply = await self._run(req, conn)
        return self._encode(reply)

    async def _run(self, req: Request, conn: _Connection) -> Reply:
        try:
            result = self._handler(req)
            if inspect.isawaitable(result):
                result = await result
        except CommandRefused as exc:
            return _error_reply(req.id, str(exc) or f"{req.cmd!r} refused")
        except Exception as exc:
            log.exception("handler failed on %r from client %s", req.cmd, conn.client_id)
            return _error_reply(req.id, f"internal error: {type(exc).__name__}: {exc}")
        if result is None:
            result = {}
        if not isinstance(result, dict):
            log.error("handler for %r returned %s, not a dict", req.cmd, type(result).__name__)
            return _error_reply(req.id, f"internal error: the handler for {req.cmd!r} returned "
                                        f"{type(result).__name__}, not a dict")
        if req.cmd == "heartbeat":
            conn.client = req.args["client"]
        return Reply(req.id, True, result)

    def _encode(self, reply: Reply) -> bytes:
        try:
            return encode_reply(reply)
        except IpcError as exc:
            log.error("cannot send the reply to request %s: %s", reply.id, exc)
            return encode_reply(_error_reply(reply.id, f"internal error: {exc}"))
