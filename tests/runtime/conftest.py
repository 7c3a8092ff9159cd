"""The served runtime for tests/runtime: waits for readiness, not a fixed time, and never
leaves a server behind (the suite-wide `served` gave up after 30 s on a loaded machine,
before its try, and so leaked the server that came up later)."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from runtime.errors import MotionbenchError
from runtime.ipc.client import RuntimeClient

READY_TIMEOUT_S = 180.0  # a spawned server and its loop process on a machine at load 15+


def _wait_answering(proc: subprocess.Popen, sock: Path) -> RuntimeClient:
    deadline = time.monotonic() + READY_TIMEOUT_S
    while True:
        assert proc.poll() is None, proc.stdout.read()
        if sock.exists():
            client = RuntimeClient(sock, timeout_s=10.0)
            try:
                client.connect()
                client.call("status")
                return client
            except (MotionbenchError, OSError):
                client.close()
        assert time.monotonic() < deadline, f"the runtime server did not answer within {READY_TIMEOUT_S:g} s"
        time.sleep(0.05)


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[RuntimeClient, subprocess.Popen, Path]]:
    """A real `python -m runtime serve` on the default rig, its socket in tmp_path, and a
    connected client; the server is terminated (and must exit cleanly) afterwards, and
    killed on every other path."""
    sock = tmp_path / "rt.sock"
    proc = subprocess.Popen([sys.executable, "-m", "runtime", "serve", "--socket", str(sock)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    client = None
    try:
        client = _wait_answering(proc, sock)
        yield client, proc, sock
    finally:
        if client is not None:
            client.close()
        ended_by_the_test = proc.poll() is not None
        proc.terminate()
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
            raise
    if not ended_by_the_test:  # SIGTERM is a clean shutdown: exit 0, the socket removed
        assert proc.returncode == 0, proc.stdout.read()
        assert not sock.exists()
