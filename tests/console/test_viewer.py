"""rerun from the console: it shows where the recording goes, and starts and stops
forwarding to a viewer at a URL (a headless rerun gRPC server stands in for the viewer)."""

from __future__ import annotations

import signal
import socket
import subprocess
import time
import warnings
from pathlib import Path

import pytest

from runtime.telemetry.readback import read_recording
from tests.console.conftest import RuntimeProcess
from tests.console.pilot import start, until
from tests.telemetry.test_forwarder import rerun_cli

pytestmark = [pytest.mark.slow, pytest.mark.rt]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def received_rows(path: Path) -> int:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return len(read_recording(path).cycles)
    except (OSError, RuntimeError, ValueError):
        return 0


async def test_recording_destination_shown_and_viewer_forwarding_on_and_off(make_app, runtime: RuntimeProcess,
                                                                           tmp_path: Path) -> None:
    port = free_port()
    received = tmp_path / "viewer.rrd"
    viewer = subprocess.Popen([rerun_cli(), "--port", str(port), "--save", str(received)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        while not listening(port):
            assert time.monotonic() < deadline, "the stand-in viewer did not listen"
            time.sleep(0.05)
        app = make_app(save_dir=tmp_path / "runs")
        (tmp_path / "runs").mkdir()
        async with app.run_test(size=(80, 24)) as pilot:
            await start(pilot, "velocity-pi")
            await pilot.press("4")
            health = str(app.query_one("#health-recording").render())
            assert str(tmp_path / "runs") in health and "not forwarding to a viewer" in health
            url = f"rerun+http://127.0.0.1:{port}/proxy"
            await pilot.press("v", *url, "enter")
            await until(pilot, lambda: app.view.viewer_url == url, what="forwarding to the viewer")
            assert url in str(app.query_one("#health-recording").render())
            await until(pilot, lambda: received_rows(received) > 100, timeout_s=30, what="rows in the viewer")
            await pilot.press("V")
            await until(pilot, lambda: app.view.viewer_url is None, what="forwarding stopped")
            assert app.view.save and Path(app.view.save).parent == tmp_path / "runs"
    finally:
        viewer.send_signal(signal.SIGINT)
        try:
            viewer.wait(10)
        except subprocess.TimeoutExpired:
            viewer.kill()
            viewer.wait(10)
