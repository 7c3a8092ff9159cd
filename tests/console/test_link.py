"""Attach or spawn: a console finds a running runtime, or starts one detached in its
own session (it outlives the console and the SSH session); --attach never spawns."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from console.link import ConsoleError, attach_or_spawn
from runtime.ipc.client import RuntimeClient, runtime_running
from tests.console.conftest import RuntimeProcess

pytestmark = [pytest.mark.slow]


def test_attach_never_spawns_and_says_what_to_do(tmp_path: Path) -> None:
    sock = tmp_path / "none.sock"
    with pytest.raises(ConsoleError, match=f"no runtime answers at {sock}.*motionbench serve --socket"):
        attach_or_spawn(sock, "sim-paper", spawn=False)
    assert not sock.exists()


def test_a_path_that_is_not_a_socket_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "file.sock"
    path.write_text("not a socket")
    with pytest.raises(ConsoleError, match="not a socket"):
        attach_or_spawn(path, "sim-paper")


def test_a_running_runtime_is_attached_not_spawned(runtime_server: RuntimeProcess) -> None:
    attached = attach_or_spawn(runtime_server.socket, "sim-paper", spawn=False)
    assert attached.socket_path == runtime_server.socket and attached.spawned_pid is None


def test_spawned_runtime_is_detached_and_outlives_its_parent(tmp_path: Path) -> None:
    sock = tmp_path / "spawned.sock"
    code = ("import sys; from pathlib import Path; from console.link import attach_or_spawn; "
            f"a = attach_or_spawn(Path({str(sock)!r}), 'sim-paper'); print(a.spawned_pid, a.log_path)")
    parent = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    pid_text, log_path = parent.stdout.split()
    pid = int(pid_text)
    try:
        assert os.getsid(pid) == pid  # its own session: a hang-up of the console's terminal does not reach it
        assert runtime_running(sock)  # the parent (the "console") has exited; the runtime serves on
        with RuntimeClient(sock) as client:
            assert client.call("status")["state"] == "idle"
        assert Path(log_path).exists()
    finally:
        os.kill(pid, signal.SIGTERM)
        deadline = time.monotonic() + 15
        while runtime_running(sock) and time.monotonic() < deadline:
            time.sleep(0.1)
