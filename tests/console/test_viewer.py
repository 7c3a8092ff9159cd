"""rerun from the console: it shows where the recording goes, and starts and stops
forwarding to a viewer at a URL (a headless rerun gRPC server stands in for the viewer)."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from runtime.telemetry.readback import read_recording
from tests.console.conftest import RuntimeProcess
from tests.console.pilot import logged, start, until
from tests.telemetry.viewer import stand_in_viewer

pytestmark = [pytest.mark.slow, pytest.mark.rt]


def received_rows(path: Path) -> int:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return len(read_recording(path).cycles)
    except (OSError, RuntimeError, ValueError):
        return 0


async def test_recording_destination_shown_and_viewer_forwarding_on_and_off(make_app, runtime: RuntimeProcess,
                                                                           tmp_path: Path) -> None:
    received = tmp_path / "viewer.rrd"
    with stand_in_viewer(received) as url:
        app = make_app(save_dir=tmp_path / "runs")
        (tmp_path / "runs").mkdir()
        async with app.run_test(size=(80, 24)) as pilot:
            await start(pilot, "velocity-pi")
            await pilot.press("4")
            health = str(app.query_one("#health-recording").render())
            assert str(tmp_path / "runs") in health and "not forwarding to a viewer" in health
            await pilot.press("v", *url, "enter")
            await until(pilot, lambda: app.view.viewer_url == url, what="forwarding to the viewer")
            assert url in str(app.query_one("#health-recording").render())
            await until(pilot, lambda: received_rows(received) > 100, timeout_s=30, what="rows in the viewer")
            await pilot.press("escape", "V")  # the URL field keeps the focus after Enter: Escape leaves it
            await until(pilot, lambda: app.view.viewer_url is None, what="forwarding stopped")
            assert app.view.save and Path(app.view.save).parent == tmp_path / "runs"


async def test_v_at_rest_says_so_and_forwards_the_next_run(make_app, runtime: RuntimeProcess, tmp_path: Path) -> None:
    """Nothing is recorded at rest, so the runtime has nothing to forward: the console says
    so, keeps the URL, and connects the viewer once the next run has started."""
    received = tmp_path / "viewer.rrd"
    with stand_in_viewer(received) as url:
        app = make_app()
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.view.connected, what="the console to attach")
            await pilot.press("v")
            assert logged(app, "nothing is being recorded now")
            await pilot.press(*url, "enter", "escape")
            assert logged(app, f"the next run started here is forwarded to {url}")
            assert not any("no run is being recorded" in line for line in app.console_log)  # not sent, not refused
            await start(pilot, "velocity-pi")
            await until(pilot, lambda: app.view.viewer_url == url, what="the next run forwarded")
            await until(pilot, lambda: received_rows(received) > 100, timeout_s=30, what="rows in the viewer")
