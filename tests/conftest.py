"""Fixtures shared by every folder of the suite."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import settings

from runtime.ipc.client import RuntimeClient

# CI (.ci/run sets MOTIONBENCH_CI) draws the same property-test examples every run, so that
# a landing never fails on an example no earlier run drew; a run elsewhere draws new ones
# and prints what it needs to reproduce a failure (add it as an @example)
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("MOTIONBENCH_CI"):
    settings.load_profile("ci")


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[RuntimeClient, subprocess.Popen, Path]]:
    """A real `python -m runtime serve` on the default rig, its socket in tmp_path, and a
    connected client; the server is terminated (and must exit) afterwards."""
    sock = tmp_path / "rt.sock"
    proc = subprocess.Popen([sys.executable, "-m", "runtime", "serve", "--socket", str(sock)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:  # a server that does not come up is stopped too, not left running
        deadline = time.monotonic() + 120  # a loaded machine: imports and the loop's set-up
        while not sock.exists():
            assert proc.poll() is None, proc.stdout.read()
            assert time.monotonic() < deadline, "runtime server did not come up"
            time.sleep(0.05)
    except BaseException:
        proc.kill()
        proc.wait(15)
        raise
    client = RuntimeClient(sock, timeout_s=10.0)
    client.connect()
    try:
        yield client, proc, sock
    finally:
        client.close()
        ended_by_the_test = proc.poll() is not None
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
    if not ended_by_the_test:  # SIGTERM is a clean shutdown: exit 0, the socket removed
        assert proc.returncode == 0, proc.stdout.read()
        assert not sock.exists()


@pytest.fixture
def server(served: tuple[RuntimeClient, subprocess.Popen, Path]) -> RuntimeClient:
    """The client of `served`."""
    return served[0]
