"""Command socket: a real CommandServer on a real Unix socket in tmp_path.

The server runs on the test's event loop; the blocking RuntimeClient runs in worker
threads (asyncio.to_thread), the way the console uses it.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from runtime.errors import CommandRefused, IpcError
from runtime.ipc.client import RuntimeClient, runtime_running
from runtime.ipc.protocol import MAX_LINE_BYTES, Request
from runtime.ipc.socket_server import CommandServer

WAIT_S = 1.5  # longest any single step may take before the test fails
PROCESS_START_S = 60.0  # a fresh interpreter importing the client (pydantic: seconds on a loaded machine)


class Recorder:
    """The handler and on_disconnect of a test server, recording what they saw."""

    def __init__(self) -> None:
        self.requests: list[Request] = []
        self.disconnects: list[str] = []
        self.disconnected = asyncio.Event()
        self.slow_s = 0.6
        self.in_flight = 0
        self.both_in = asyncio.Event()

    async def handle(self, req: Request) -> dict | None:
        self.requests.append(req)
        if req.cmd == "status":
            return {"state": "idle", "t_s": 0.25}
        if req.cmd == "set":
            return {"path": req.args["path"], "value": req.args["value"]}
        if req.cmd == "start":
            if req.args["preset"] == "missing":
                raise CommandRefused("no preset named 'missing'; available: step, sweep")
            return {"started": req.args}
        if req.cmd == "abort":
            raise RuntimeError("boom")
        if req.cmd == "reset":
            await asyncio.sleep(self.slow_s)
            return {"reset": True}
        if req.cmd == "presets":  # returns only once two of them are in flight at the same time
            self.in_flight += 1
            if self.in_flight == 2:
                self.both_in.set()
            await asyncio.wait_for(self.both_in.wait(), WAIT_S)
            return {"presets": ["step"]}
        if req.cmd == "stop":
            return None
        if req.cmd == "disconnect_viewer":
            return ["not", "a", "dict"]  # type: ignore[return-value]
        if req.cmd == "connect_viewer":
            return {"latency_s": float("nan")}
        return {}

    def on_disconnect(self, client_id: str) -> None:
        self.disconnects.append(client_id)
        self.disconnected.set()

    async def next_disconnect(self) -> str:
        await asyncio.wait_for(self.disconnected.wait(), WAIT_S)
        self.disconnected.clear()
        return self.disconnects[-1]


@pytest.fixture
def sock_path(tmp_path: Path) -> Path:
    return tmp_path / "run" / "rt.sock"


@pytest.fixture
def rec() -> Recorder:
    return Recorder()


@pytest.fixture
async def server(sock_path: Path, rec: Recorder) -> AsyncIterator[CommandServer]:
    srv = CommandServer(sock_path, rec.handle)
    srv.on_disconnect = rec.on_disconnect
    await srv.start()
    yield srv
    await srv.stop()


async def call(client: RuntimeClient, cmd: str, /, **args: object) -> dict:
    return await asyncio.to_thread(client.call, cmd, **args)


async def wait_until(predicate, what: str) -> None:
    deadline = time.monotonic() + WAIT_S
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.01)


class Raw:
    """A raw connection speaking bytes, to send what no client would."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer

    @classmethod
    async def open(cls, path: Path) -> Raw:
        return cls(*await asyncio.open_unix_connection(os.fspath(path)))

    async def send(self, data: bytes) -> None:
        self.writer.write(data)
        await self.writer.drain()

    async def reply(self) -> dict:
        line = await asyncio.wait_for(self.reader.readline(), WAIT_S)
        assert line.endswith(b"\n"), f"connection closed: {line!r}"
        return json.loads(line)

    async def close(self) -> None:
        self.writer.close()
        await self.writer.wait_closed()


# --------------------------------------------------------------------------- lifecycle


async def test_start_and_stop_create_and_remove_the_socket(sock_path: Path, rec: Recorder) -> None:
    srv = CommandServer(sock_path, rec.handle)
    assert not sock_path.exists()
    await srv.start()
    assert srv.serving and stat.S_ISSOCK(os.stat(sock_path).st_mode)
    assert runtime_running(sock_path)
    assert sorted(os.listdir(sock_path.parent)) == ["rt.sock", "rt.sock.lock"]  # no temporary left
    await srv.stop()
    assert not srv.serving and not sock_path.exists()
    assert not runtime_running(sock_path)
    await srv.stop()  # idempotent
    await srv.start()  # and the path can be served again
    assert runtime_running(sock_path)
    await srv.stop()


async def test_socket_is_owner_only_and_dir_is_private(sock_path: Path, rec: Recorder) -> None:
    old = os.umask(0)  # the modes must not depend on the umask
    try:
        srv = CommandServer(sock_path, rec.handle)
        await srv.start()
    finally:
        os.umask(old)
    try:
        assert stat.S_IMODE(os.stat(sock_path).st_mode) == 0o600
        assert stat.S_IMODE(os.stat(sock_path.parent).st_mode) == 0o700
        assert stat.S_IMODE(os.stat(srv.lock_path).st_mode) == 0o600
    finally:
        await srv.stop()


@pytest.mark.parametrize("mode", [0o755, 0o770, 0o1777])
async def test_socket_dir_open_to_others_is_refused_and_left_as_it_is(tmp_path: Path, rec: Recorder,
                                                                      mode: int) -> None:
    folder = tmp_path / "run"
    folder.mkdir()
    os.chmod(folder, mode)
    with pytest.raises(IpcError, match=f"has mode {mode:04o}, not 0700.*chmod 700 {folder}"):
        await CommandServer(folder / "rt.sock", rec.handle).start()
    assert stat.S_IMODE(os.stat(folder).st_mode) == mode  # never chmod a directory we did not create
    assert os.listdir(folder) == []  # nothing made in it, not even the lock file


async def test_socket_dir_that_is_a_symlink_is_refused(tmp_path: Path, rec: Recorder) -> None:
    real = tmp_path / "real"
    real.mkdir(mode=0o700)
    (tmp_path / "link").symlink_to(real)
    with pytest.raises(IpcError, match="is a symbolic link"):
        await CommandServer(tmp_path / "link" / "rt.sock", rec.handle).start()
    assert os.listdir(real) == []


async def test_stop_closes_clients_without_reporting_them_lost(server: CommandServer, rec: Recorder,
                                                                sock_path: Path) -> None:
    raw = await Raw.open(sock_path)
    await wait_until(lambda: server.clients == 1, "the client to be accepted")
    await server.stop()
    assert server.clients == 0
    assert await asyncio.wait_for(raw.reader.read(), WAIT_S) == b""  # server closed it
    assert rec.disconnects == []
    await raw.close()


# --------------------------------------------------------------------------- calls


async def test_call_round_trip(server: CommandServer, rec: Recorder, sock_path: Path) -> None:
    with RuntimeClient(sock_path) as client:
        assert await call(client, "status") == {"state": "idle", "t_s": 0.25}
        assert await call(client, "set", path="controller.kp", value=2.5) == {"path": "controller.kp", "value": 2.5}
        started = await call(client, "start", preset="step")
    assert started == {"started": {"preset": "step", "rig": None, "set": {}, "save": None}}
    assert [r.cmd for r in rec.requests] == ["status", "set", "start"]
    assert len({r.id for r in rec.requests}) == 3  # a fresh id per call


async def test_handler_may_be_a_plain_function(sock_path: Path) -> None:
    async with CommandServer(sock_path, lambda req: {"cmd": req.cmd}):
        with RuntimeClient(sock_path) as client:
            assert await call(client, "presets") == {"cmd": "presets"}


async def test_refused_command_raises_command_refused(server: CommandServer, sock_path: Path) -> None:
    with RuntimeClient(sock_path) as client:
        with pytest.raises(CommandRefused, match=r"^no preset named 'missing'; available: step, sweep$"):
            await call(client, "start", preset="missing")
        assert await call(client, "status") == {"state": "idle", "t_s": 0.25}


async def test_refused_command_is_ok_false_on_the_wire(server: CommandServer, sock_path: Path) -> None:
    raw = await Raw.open(sock_path)
    await raw.send(b'{"id": 9, "cmd": "start", "args": {"preset": "missing"}}\n')
    assert await raw.reply() == {"id": 9, "ok": False, "error": "no preset named 'missing'; available: step, sweep"}
    await raw.close()


async def test_handler_exception_is_an_error_reply_and_server_keeps_serving(
        server: CommandServer, sock_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.ERROR, logger="runtime.ipc.socket_server"):
        with RuntimeClient(sock_path) as client:
            with pytest.raises(CommandRefused, match=r"^internal error: RuntimeError: boom$"):
                await call(client, "abort")
            assert await call(client, "status") == {"state": "idle", "t_s": 0.25}
        with RuntimeClient(sock_path) as other:  # and new clients still get in
            assert await call(other, "status") == {"state": "idle", "t_s": 0.25}
    assert any(r.exc_info and "boom" in str(r.exc_info[1]) for r in caplog.records)


async def test_bad_handler_results(server: CommandServer, sock_path: Path) -> None:
    with RuntimeClient(sock_path) as client:
        assert await call(client, "stop") == {}  # None counts as {}
        with pytest.raises(CommandRefused, match="internal error: .*returned list, not a dict"):
            await call(client, "disconnect_viewer")
        with pytest.raises(CommandRefused, match=r"internal error: .*result\.latency_s is nan"):
            await call(client, "connect_viewer")
        assert await call(client, "status") == {"state": "idle", "t_s": 0.25}


async def test_invalid_command_is_refused_locally(server: CommandServer, rec: Recorder, sock_path: Path) -> None:
    with RuntimeClient(sock_path) as client:
        with pytest.raises(IpcError, match="unknown command"):
            await call(client, "launch")
        with pytest.raises(IpcError, match="'args.value'"):
            await call(client, "set", path="a", value=float("nan"))
        assert await call(client, "status") == {"state": "idle", "t_s": 0.25}
    assert [r.cmd for r in rec.requests] == ["status"]


# --------------------------------------------------------------------------- malformed input


MALFORMED = [
    (b"this is not json\n", "not valid JSON"),
    (b"[1, 2]\n", "JSON object"),
    (b'{"id": 1, "cmd": "launch", "args": {}}\n', "unknown command"),
    (b'{"id": 2, "cmd": "set", "args": {"path": "a", "value": NaN}}\n', "'args.value'"),
    (b'{"id": 3, "cmd": "set", "args": {"path": "a", "value": true}}\n', "'args.value'"),
    (b'{"id": 4, "cmd": "stop", "args": {"now": 1}}\n', "'args.now'"),
    (b'{"id": 5, "cmd": "estop", "args": {"reason": "' + b"x" * (MAX_LINE_BYTES + 10) + b'"}}\n', "longer than"),
    (b"\xff\xfe\n", "UTF-8"),
]


@pytest.mark.parametrize(("data", "fragment"), MALFORMED, ids=[m[1] for m in MALFORMED])
async def test_malformed_line_gets_error_and_connection_still_works(
        server: CommandServer, sock_path: Path, data: bytes, fragment: str) -> None:
    raw = await Raw.open(sock_path)
    await raw.send(data)
    bad = await raw.reply()
    assert bad["id"] is None and bad["ok"] is False and fragment in bad["error"]
    await raw.send(b'{"id": 42, "cmd": "status", "args": {}}\n')
    assert await raw.reply() == {"id": 42, "ok": True, "result": {"state": "idle", "t_s": 0.25}}
    await raw.close()


async def test_pipelined_lines_in_one_write_are_answered_in_order(server: CommandServer, sock_path: Path) -> None:
    raw = await Raw.open(sock_path)
    await raw.send(b'{"id": 1, "cmd": "status", "args": {}}\n\n  \nnope\n'
                   b'{"id": 2, "cmd": "set", "args": {"path": "p", "value": -1e-3}}\n')
    assert (await raw.reply())["id"] == 1  # blank lines are skipped without a reply
    assert (await raw.reply())["id"] is None
    assert await raw.reply() == {"id": 2, "ok": True, "result": {"path": "p", "value": -0.001}}
    await raw.close()


async def test_line_split_across_writes(server: CommandServer, sock_path: Path) -> None:
    raw = await Raw.open(sock_path)
    for chunk in (b'{"id": 5, "cm', b'd": "status", "ar', b'gs": {}}', b"\n"):
        await raw.send(chunk)
        await asyncio.sleep(0.01)
    assert (await raw.reply())["id"] == 5
    await raw.close()


# --------------------------------------------------------------------------- many clients


async def test_two_clients_at_once(server: CommandServer, rec: Recorder, sock_path: Path) -> None:
    with RuntimeClient(sock_path) as a, RuntimeClient(sock_path) as b:
        await wait_until(lambda: server.clients == 2, "both clients")
        # each reply waits until both requests are in the handler: only concurrency passes
        ra, rb = await asyncio.gather(call(a, "presets"), call(b, "presets"))
    assert ra == rb == {"presets": ["step"]}
    await wait_until(lambda: server.clients == 0, "both clients to leave")


async def test_one_client_from_many_threads(server: CommandServer, sock_path: Path) -> None:
    errors: list[BaseException] = []

    def worker(n: int, client: RuntimeClient) -> None:
        try:
            for i in range(20):
                value = n * 1000 + i
                assert client.call("set", path=f"t{n}", value=value) == {"path": f"t{n}", "value": value}
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    def run_all(client: RuntimeClient) -> None:
        threads = [threading.Thread(target=worker, args=(n, client)) for n in range(6)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(WAIT_S)

    with RuntimeClient(sock_path) as client:
        await asyncio.to_thread(run_all, client)
    assert errors == []


# --------------------------------------------------------------------------- disconnects


async def test_on_disconnect_when_client_closes(server: CommandServer, rec: Recorder, sock_path: Path) -> None:
    client = RuntimeClient(sock_path)
    await call(client, "heartbeat", client="console-A")
    await asyncio.to_thread(client.close)
    assert await rec.next_disconnect() == "console-A"

    anonymous = RuntimeClient(sock_path)
    await call(anonymous, "status")
    await asyncio.to_thread(anonymous.close)
    assert (await rec.next_disconnect()).startswith("conn-")  # never sent a heartbeat
    assert server.clients == 0


async def test_on_disconnect_when_socket_dropped_abruptly(server: CommandServer, rec: Recorder,
                                                          sock_path: Path) -> None:
    raw = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    await asyncio.to_thread(raw.connect, os.fspath(sock_path))
    raw.sendall(b'{"id": 1, "cmd": "heartbeat", "args": {"client": "console-B"}}\n')
    raw.settimeout(WAIT_S)
    assert json.loads(await asyncio.to_thread(raw.recv, 4096))["ok"] is True
    raw.sendall(b'{"id": 2, "cmd": "sta')  # half a line, then gone
    raw.close()
    assert await rec.next_disconnect() == "console-B"


async def test_on_disconnect_when_client_process_is_killed(server: CommandServer, rec: Recorder,
                                                           sock_path: Path) -> None:
    code = ("import sys, time\n"
            "from runtime.ipc.client import RuntimeClient\n"
            "c = RuntimeClient(sys.argv[1])\n"
            "c.call('heartbeat', client='console-C')\n"
            "print('ready', flush=True)\n"
            "time.sleep(30)\n")
    proc = subprocess.Popen([sys.executable, "-c", code, os.fspath(sock_path)], stdout=subprocess.PIPE)
    try:
        assert (await asyncio.wait_for(asyncio.to_thread(proc.stdout.readline), PROCESS_START_S)) == b"ready\n"
        proc.send_signal(signal.SIGKILL)
        assert await rec.next_disconnect() == "console-C"
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()


async def test_failing_on_disconnect_does_not_hurt_the_server(server: CommandServer, sock_path: Path) -> None:
    def explode(client_id: str) -> None:
        raise ValueError("callback bug")

    server.on_disconnect = explode
    client = RuntimeClient(sock_path)
    await call(client, "status")
    await asyncio.to_thread(client.close)
    await wait_until(lambda: server.clients == 0, "the client to leave")
    with RuntimeClient(sock_path) as again:
        assert await call(again, "status") == {"state": "idle", "t_s": 0.25}


# --------------------------------------------------------------------------- one runtime per path


async def test_second_server_on_live_path_refused(server: CommandServer, rec: Recorder, sock_path: Path) -> None:
    second = CommandServer(sock_path, rec.handle)
    with pytest.raises(IpcError, match=f"a runtime is already running at {sock_path}"):
        await second.start()
    assert not second.serving
    await second.stop()  # harmless
    with RuntimeClient(sock_path) as client:  # the first one was not disturbed
        assert await call(client, "status") == {"state": "idle", "t_s": 0.25}


async def test_foreign_listener_on_path_refused(sock_path: Path, rec: Recorder) -> None:
    sock_path.parent.mkdir(mode=0o700)
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(os.fspath(sock_path))
    listener.listen()
    try:
        with pytest.raises(IpcError, match="a runtime is already running at"):
            await CommandServer(sock_path, rec.handle).start()
        assert stat.S_ISSOCK(os.stat(sock_path).st_mode)  # not removed
    finally:
        listener.close()


async def test_stale_socket_file_is_replaced(sock_path: Path, rec: Recorder) -> None:
    sock_path.parent.mkdir(mode=0o700)
    dead = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    dead.bind(os.fspath(sock_path))
    dead.close()  # the file stays, nobody listens: what a crashed runtime leaves
    os.chmod(sock_path, 0o644)  # a mark that the replacement will not have (inode numbers get reused)
    assert not runtime_running(sock_path)
    async with CommandServer(sock_path, rec.handle):
        assert stat.S_IMODE(os.stat(sock_path).st_mode) == 0o600
        with RuntimeClient(sock_path) as client:
            assert await call(client, "status") == {"state": "idle", "t_s": 0.25}


async def test_non_socket_file_is_left_alone(sock_path: Path, rec: Recorder) -> None:
    sock_path.parent.mkdir(mode=0o700)
    sock_path.write_text("precious")
    with pytest.raises(IpcError, match="exists and is not a socket"):
        await CommandServer(sock_path, rec.handle).start()
    assert sock_path.read_text() == "precious"


async def test_too_long_socket_path_refused(tmp_path: Path, rec: Recorder) -> None:
    path = tmp_path / ("d" * 120) / "rt.sock"
    with pytest.raises(IpcError, match="MOTIONBENCH_SOCKET"):
        await CommandServer(path, rec.handle).start()
    with pytest.raises(IpcError, match="AF_UNIX"):
        RuntimeClient(path).connect()


async def test_socket_path_at_the_length_limit_works(tmp_path: Path, rec: Recorder) -> None:
    room = 107 - len(os.fsencode(tmp_path)) - len("/s") - 1
    path = tmp_path / ("d" * room) / "s"  # 107 bytes: no room for a temporary name, bound in place
    assert len(os.fsencode(path)) == 107
    async with CommandServer(path, rec.handle):
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
        with RuntimeClient(path) as client:
            assert await call(client, "status") == {"state": "idle", "t_s": 0.25}


@pytest.mark.skipif(os.getuid() != 0, reason="needs root to give a directory to another user")
async def test_socket_dir_of_another_user_refused(tmp_path: Path, rec: Recorder) -> None:
    theirs = tmp_path / "theirs"
    theirs.mkdir(mode=0o700)
    os.chown(theirs, 65534, 65534)
    with pytest.raises(IpcError, match="belongs to uid 65534, not to you.*remove it"):
        await CommandServer(theirs / "rt.sock", rec.handle).start()


# --------------------------------------------------------------------------- client failures


async def test_client_without_runtime(sock_path: Path) -> None:
    client = RuntimeClient(sock_path)
    expected = f"no runtime at {sock_path} (start one with `motionbench serve`)"
    with pytest.raises(IpcError) as info:
        client.connect()
    assert str(info.value) == expected
    with pytest.raises(IpcError, match="no runtime at"):
        client.call("status")
    assert not runtime_running(sock_path)


async def test_client_timeout_on_slow_handler(server: CommandServer, rec: Recorder, sock_path: Path) -> None:
    rec.slow_s = 3.0  # the reply comes after 3 s: far after the 0.2 s timeout, even on a busy machine
    client = RuntimeClient(sock_path, timeout_s=0.2)
    started = time.monotonic()
    with pytest.raises(IpcError, match=r"no reply to 'reset' from the runtime at .* within 0.2 s"):
        await call(client, "reset")
    assert time.monotonic() - started < rec.slow_s  # gave up, did not wait for the reply
    # the late reply to 'reset' arrives first and must be skipped, not taken for this one
    client.timeout_s = rec.slow_s + WAIT_S
    assert await call(client, "status") == {"state": "idle", "t_s": 0.25}
    client.close()


async def test_client_sees_runtime_go_away_then_reconnects(sock_path: Path, rec: Recorder) -> None:
    srv = CommandServer(sock_path, rec.handle)
    await srv.start()
    client = RuntimeClient(sock_path)
    await call(client, "status")
    await srv.stop()
    with pytest.raises(IpcError, match="lost the connection to the runtime"):
        await call(client, "status")
    with pytest.raises(IpcError, match="no runtime at"):
        await call(client, "status")
    async with CommandServer(sock_path, rec.handle):  # a new runtime: the same client carries on
        assert await call(client, "status") == {"state": "idle", "t_s": 0.25}
    client.close()


async def test_close_from_another_thread_cuts_a_waiting_call(server: CommandServer, sock_path: Path) -> None:
    client = RuntimeClient(sock_path)
    client.connect()
    pending = asyncio.ensure_future(call(client, "reset"))
    await asyncio.sleep(0.1)
    await asyncio.to_thread(client.close)
    with pytest.raises(IpcError, match="client was closed"):
        await asyncio.wait_for(pending, WAIT_S)
