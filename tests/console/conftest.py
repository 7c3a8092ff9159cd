"""A real runtime server on the simulator for the console's tests: one process per
test module, in its own temp dir with its own socket, driven at wall-clock pace."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Iterator

import pytest

from console.app import ConsoleApp
from console.terminal import launch_environ, utf8_locale
from runtime.config.load import presets_dir
from runtime.errors import CommandRefused
from runtime.ipc.client import Probe, RuntimeClient, probe
from runtime.presets import load_preset


TEST_HEARTBEAT_TIMEOUT_S = 2.0
"""The test rig's console heartbeat timeout. The default rig's 0.5 s is for a bench;
on a shared 2-core CI machine a loaded moment can stall a heartbeat that long, and a
flow test must not trip on that. The heartbeat-loss policy itself is tested end to
end (test_tmux.py) and in tests/runtime/test_serve.py."""


@pytest.fixture(autouse=True)
def utf8_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    """The pilot tests draw as on a UTF-8 terminal whatever locale the suite was started in:
    in the POSIX locale the console draws in ASCII (console.terminal.launch_environ), and
    the snapshots are of the full drawing. test_locale.py sets its own locale over this."""
    if not utf8_locale(launch_environ()):
        monkeypatch.setenv("LANG", "C.UTF-8")


STARTUP_TIMEOUT_S = 180.0
"""How long a runtime server may take to listen: generous, it is a deadline on an
event (the socket answers), not a sleep; a loaded 2-core machine needs it."""


def make_test_rig(folder: Path) -> Path:
    """The default simulated rig, but with `TEST_HEARTBEAT_TIMEOUT_S`."""
    text = (presets_dir() / "rigs" / "sim-paper.yaml").read_text()
    assert "heartbeat_timeout_s: 0.5" in text
    path = folder / "sim-console-test.yaml"
    path.write_text(text.replace("name: sim-paper", "name: sim-console-test")
                    .replace("heartbeat_timeout_s: 0.5", f"heartbeat_timeout_s: {TEST_HEARTBEAT_TIMEOUT_S}"))
    return path


class StatusWatch:
    """Status checks on a runtime through a plain client (whoever started the runtime)."""

    def __init__(self, client: RuntimeClient) -> None:
        self.client = client

    def status(self) -> dict:
        return self.client.call("status")

    def wait_status(self, predicate: Callable[[dict], bool], timeout_s: float = 15.0) -> dict:
        deadline = time.monotonic() + timeout_s
        while not predicate(status := self.status()):
            assert time.monotonic() < deadline, f"runtime status never matched: {status}"
            time.sleep(0.05)
        return status


class RuntimeProcess(StatusWatch):
    """A `python -m runtime serve` child and a plain client to set it up and check it."""

    def __init__(self, folder: Path, rig: Path | None = None) -> None:
        """Args: rig: the rig file to serve; `make_test_rig` when None."""
        self.folder = folder
        self.socket = folder / "rt.sock"
        self.log = folder / "runtime.log"
        rig = rig if rig is not None else make_test_rig(folder)
        command = [sys.executable, "-m", "runtime", "serve", "--rig", str(rig), "--socket", str(self.socket)]
        with open(self.log, "wb") as log:
            self.proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)
        try:
            self._wait_listening(STARTUP_TIMEOUT_S)
            super().__init__(RuntimeClient(self.socket, timeout_s=10.0))
        except BaseException:  # a server that did not come up (or a ^C meanwhile) must not be left behind
            self._kill()
            raise

    def _wait_listening(self, timeout_s: float) -> None:
        """Until the server answers on its socket (not merely created it), or it died."""
        deadline = time.monotonic() + timeout_s
        while probe(self.socket) is not Probe.LIVE:
            assert self.proc.poll() is None, f"the runtime server exited: {self.log.read_text()}"
            assert time.monotonic() < deadline, f"the runtime server did not come up in {timeout_s:g} s: " \
                                                f"{self.log.read_text()}"
            time.sleep(0.05)

    def settle(self) -> None:
        """Back to idle after a test: heartbeat (a console may have gone), abort, reset."""
        self.client.call("heartbeat", client="test-settle")
        try:
            self.client.call("abort")
        except CommandRefused:
            pass
        # torque off, the run over, both axes coasted below the rig's standstill (1 rad/s): a reset needs it
        status = self.wait_status(lambda s: not s["live"]["torque_on"] and s.get("run", {}).get("ended", True)
                                  and abs(s["live"]["motor_velocity_rad_s"]) < 0.5
                                  and abs(s["live"]["load_velocity_rad_s"]) < 0.5)
        if status["state"] == "tripped":
            self.client.call("heartbeat", client="test-settle")
            self.client.call("reset")
        self.wait_status(lambda s: s["state"] == "idle")

    def close(self) -> None:
        self.client.close()
        self._kill()

    def _kill(self) -> None:
        """SIGTERM, then SIGKILL if it has not gone in 15 s; reaped either way."""
        self.proc.terminate()
        try:
            self.proc.wait(15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)


@pytest.fixture(scope="module")
def runtime_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RuntimeProcess]:
    server = RuntimeProcess(tmp_path_factory.mktemp("rt"))
    try:
        yield server
    finally:
        server.close()


@pytest.fixture
def runtime(runtime_server: RuntimeProcess) -> Iterator[RuntimeProcess]:
    """The module's runtime, idle at the start and put back to idle afterwards."""
    runtime_server.settle()
    yield runtime_server
    runtime_server.settle()


@pytest.fixture
def make_app(runtime: RuntimeProcess, tmp_path: Path) -> Callable[..., ConsoleApp]:
    """A console attached to the module's runtime; runs last 30 s unless told otherwise."""

    def make(**kwargs) -> ConsoleApp:
        kwargs.setdefault("start_overrides", {"duration_s": 30.0})
        kwargs.setdefault("save_dir", tmp_path)
        kwargs.setdefault("load_preset", load_preset)  # the full check, as `motionbench console` has it
        return ConsoleApp(runtime.socket, **kwargs)

    return make
