"""A headless stand-in for the rerun viewer: rerun's own gRPC server on a free loopback
port, saving what it receives to a file; for the tests that stream to a viewer."""

from __future__ import annotations

import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def rerun_cli() -> str:
    exe = Path(sys.executable).with_name("rerun")
    return str(exe) if exe.exists() else (shutil.which("rerun") or "rerun")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


@contextmanager
def stand_in_viewer(received: Path, timeout_s: float = 30.0) -> Iterator[str]:
    """Start the server, wait until it listens, yield its URL; stop it (SIGINT, so that it
    completes `received`) afterwards."""
    port = free_port()
    viewer = subprocess.Popen([rerun_cli(), "--port", str(port), "--save", str(received)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + timeout_s
        while not _listening(port):
            if time.monotonic() > deadline:
                raise TimeoutError(f"the stand-in viewer did not listen on port {port} within {timeout_s:g} s")
            time.sleep(0.05)
        yield f"rerun+http://127.0.0.1:{port}/proxy"
    finally:
        viewer.send_signal(signal.SIGINT)
        try:
            viewer.wait(10)
        except subprocess.TimeoutExpired:
            viewer.kill()
            viewer.wait(10)
