"""The E-stop goes first: it latches in the loop within 20 ms of its request while every
other worker of the server is held up (issue 18, "The E-stop waits behind other commands").

The server is a real `motionbench serve` process at wall-clock pace. The blockers are
what held the old server's threads for ever: starts whose preset is a FIFO nobody
writes, and connect_viewer to a listener that accepts TCP but never says a word; on top
of them clients polling status as fast as they can.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from runtime import daemon as serve_module
from runtime.ipc.client import RuntimeClient

pytestmark = [pytest.mark.slow, pytest.mark.rt]

# The requirement. What it has to hold at 1 kHz: the E-stop's request reaches the
# event loop, which hands it to the E-stop thread (one wake-up), which sends it down the
# pipe; the loop polls the pipe every cycle (1 ms) and may first handle the one ordinary
# command already there (one more cycle). About 2 ms plus two wake-ups of an unloaded
# machine (~0.1 ms each); the rest of the 20 ms is for the scheduler of a busy one (a few
# 4 ms ticks at HZ=250). Measured here it is ~1-3 ms; the old server took seconds to never.
ESTOP_LATCH_LIMIT_S = 0.020


class SilentListener:
    """A TCP listener on loopback that accepts every connection and never says a word."""

    def __init__(self) -> None:
        self._sock = socket.create_server(("127.0.0.1", 0), backlog=64)
        self.url = f"rerun+http://127.0.0.1:{self._sock.getsockname()[1]}/proxy"
        self.accepted: list[socket.socket] = []
        self._thread = threading.Thread(target=self._accept, daemon=True)
        self._thread.start()

    def _accept(self) -> None:
        while True:
            try:
                conn, _ = self._sock.accept()
            except OSError:
                return
            self.accepted.append(conn)

    def close(self) -> None:
        self._sock.close()
        for conn in self.accepted:
            conn.close()


class HeldRequest:
    """One request on its own connection, sent at once, its reply read in a thread."""

    def __init__(self, path: Path, cmd: str, args: dict) -> None:
        self.reply: dict | None = None
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock.connect(os.fspath(path))
        self._sock.sendall(json.dumps({"id": 1, "cmd": cmd, "args": args}).encode() + b"\n")
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        data = b""
        try:
            while not data.endswith(b"\n"):
                chunk = self._sock.recv(65536)
                if not chunk:
                    return
                data += chunk
        except OSError:
            return
        self.reply = json.loads(data)

    def wait(self, timeout_s: float) -> dict | None:
        self._thread.join(timeout_s)
        return self.reply

    def close(self) -> None:
        self._sock.close()


def wait_for(predicate, timeout_s: float) -> bool:  # noqa: ANN001
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


@pytest.fixture
def listener() -> Iterator[SilentListener]:
    silent = SilentListener()
    yield silent
    silent.close()


@pytest.fixture
def fifo(tmp_path: Path) -> Iterator[Path]:
    path = tmp_path / "never-written.yaml"
    os.mkfifo(path)
    yield path
    try:  # release a reader the old server left blocked on it, if any
        fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
        os.close(fd)
    except OSError:
        pass


class StatusFlood:
    """Clients polling status back to back until stopped."""

    def __init__(self, path: Path, clients: int) -> None:
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._poll, args=(path,), daemon=True) for _ in range(clients)]
        for thread in self._threads:
            thread.start()

    def _poll(self, path: Path) -> None:
        client = RuntimeClient(path, timeout_s=5.0)
        while not self._stop.is_set():
            try:
                client.call("status")
            except Exception:  # noqa: BLE001 - a flood, not a check
                time.sleep(0.01)
        client.close()

    def stop(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(10)


def start_run(client: RuntimeClient) -> None:
    client.call("start", preset="velocity-pi", rig=None, set={"duration_s": 30.0}, save=None)
    assert wait_for(lambda: client.call("status")["state"] == "running", 10.0)


def test_estop_latches_within_20_ms_while_every_other_worker_is_held(served, listener: SilentListener,
                                                                      fifo: Path) -> None:  # noqa: ANN001
    client, proc, sock = served
    start_run(client)
    print("loop real-time set-up:", client.call("status")["realtime"])
    workers = getattr(serve_module, "OUTSIDE_WORKERS", 4) + getattr(serve_module, "LOOP_CALL_WORKERS", 6)
    held = [HeldRequest(sock, "connect_viewer", {"url": listener.url}) for _ in range(workers)]
    held += [HeldRequest(sock, "start", {"preset": str(fifo), "rig": None, "set": {}, "save": None})
             for _ in range(workers)]
    flood = StatusFlood(sock, 8)
    try:
        # the viewer connections have reached the silent listener: workers are held now
        wait_for(lambda: len(listener.accepted) >= getattr(serve_module, "OUTSIDE_WORKERS", 1), 5.0)
        estopper = RuntimeClient(sock, timeout_s=5.0)
        estopper.connect()  # as the console's E-stop connection is: open before the key is pressed
        sent_s = time.monotonic()
        reply = estopper.call("estop", reason="test: every worker held")
        latch_s = reply["latched_s"] - reply["received_s"]
        print(f"E-stop latched {latch_s * 1e3:.2f} ms after the server received it, "
              f"{(reply['latched_s'] - sent_s) * 1e3:.2f} ms after the client sent it")
        assert 0.0 <= latch_s <= ESTOP_LATCH_LIMIT_S, reply
        assert reply["latched_s"] >= sent_s  # the same clock: the loop latched after the request
        assert wait_for(lambda: estopper.call("status")["state"] == "tripped", 2.0)

        # the E-stop as a signal, in the same state
        os.kill(proc.pid, signal.SIGUSR1)
        assert wait_for(lambda: (estopper.call("status")["last_estop"] or {}).get("reason", "").startswith("SIGUSR1"),
                        5.0)
        by_signal = estopper.call("status")["last_estop"]
        assert 0.0 <= by_signal["latched_s"] - by_signal["received_s"] <= ESTOP_LATCH_LIMIT_S, by_signal

        # heartbeats are answered at once too (never queued behind a worker)
        assert estopper.call("heartbeat", client="test")["state"] == "tripped"

        # and every held request got its answer in bounded time, each saying why
        replies = [request.wait(30.0) for request in held]
        viewer_errors = [r["error"] for r in replies[:workers] if r is not None and not r["ok"]]
        start_errors = [r["error"] for r in replies[workers:] if r is not None and not r["ok"]]
        assert len(viewer_errors) == workers, replies
        assert all("no rerun viewer answered" in e or "still stuck" in e for e in viewer_errors), viewer_errors
        assert len(start_errors) == workers and all("is a FIFO" in e for e in start_errors), replies
        estopper.close()
    finally:
        flood.stop()
        for request in held:
            request.close()


def test_sigterm_stops_serve_while_requests_are_held(served, listener: SilentListener,
                                                     fifo: Path) -> None:  # noqa: ANN001
    client, proc, sock = served
    start_run(client)
    held = [HeldRequest(sock, "connect_viewer", {"url": listener.url}) for _ in range(8)]
    held += [HeldRequest(sock, "start", {"preset": str(fifo), "rig": None, "set": {}, "save": None})
             for _ in range(8)]
    try:
        wait_for(lambda: len(listener.accepted) >= 1, 5.0)
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(30)  # a guard against a hang, not a timing: the old server never exited
        except subprocess.TimeoutExpired:
            pytest.fail("SIGTERM did not stop `motionbench serve` while requests were held")
        assert proc.returncode == 0, proc.stdout.read()
        assert not sock.exists()
    finally:
        for request in held:
            request.close()
