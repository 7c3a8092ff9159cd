"""The Demo tab with Pilot, against a real runtime on the simulator: the list of demos,
a demo playing with its caption and what comes next, and the pause, next and end keys."""

from __future__ import annotations

from pathlib import Path

import pytest

from console.app import ConsoleApp
from console.views.demo import DemoView, demo_text
from console.status import parse_status
from tests.console.conftest import RuntimeProcess
from tests.console.pilot import connected, until

pytestmark = [pytest.mark.slow, pytest.mark.rt]

DEMO = """name: pilot-demo
description: three short runs for the Demo tab's test
rest_s: 1.0
steps:
  - preset: velocity-pi
    set: {duration_s: 8.0}
    caption: first, a velocity step
  - preset: velocity-pi
    set: {duration_s: 2.0}
    caption: second, the same again
  - preset: position-cascade
    set: {duration_s: 8.0}
    caption: third, a move
"""
"""The first and the last run are long enough for the pause and the end keys to land in
them on a loaded machine (the key, the console's command thread and the runtime take
seconds there; with 2 s runs the pause landed in the second run)."""


def demo_state(app: ConsoleApp) -> str | None:
    return (app.view.demo or {}).get("state")


async def test_the_demo_tab_lists_the_demos(make_app) -> None:
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await connected(pilot)
        await pilot.press("5")
        view = app.query_one(DemoView)
        await until(pilot, lambda: {"open-day", "lecture-1"} <= set(view.names), what="the demo list")
        assert app.active_tab == "demo"


async def test_play_pause_next_and_end_a_demo(make_app, runtime: RuntimeProcess, tmp_path: Path) -> None:
    path = tmp_path / "pilot-demo.yaml"
    path.write_text(DEMO)
    app = make_app(demo=str(path), save_dir=tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        await connected(pilot)
        await until(pilot, lambda: demo_state(app) == "running", what="the demo's first run")
        assert app.active_tab == "demo"
        panel = str(app.query_one("#demo-panel").render())
        assert "first, a velocity step" in panel and "next: velocity-pi: second, the same again" in panel
        await pilot.press("space")  # pause: the playlist holds after this run
        await until(pilot, lambda: demo_state(app) == "paused", timeout_s=30, what="paused after the run")
        assert app.view.demo["runs_done"] == 1
        await pilot.press("space")  # resume
        await until(pilot, lambda: demo_state(app) in ("resting", "running") and app.view.demo["current"]["step"] == 1,
                    timeout_s=30, what="the second step")
        await until(pilot, lambda: demo_state(app) == "running", timeout_s=30, what="the second run")
        await pilot.press("n")  # next: this run safe-stops, the third step follows
        await until(pilot, lambda: (app.view.demo or {}).get("current", {}).get("step") == 2
                    and demo_state(app) == "running", timeout_s=30, what="the third step after n")
        await pilot.press("X")  # end the demo: the run brakes, nothing more starts
        await until(pilot, lambda: demo_state(app) == "stopped", timeout_s=30, what="the demo ended")
    runtime.wait_status(lambda s: s["state"] == "idle")
    assert len(list(tmp_path.glob("pilot-demo-*.rrd"))) == 3


def test_the_panel_says_a_trip_and_its_reason() -> None:
    view = parse_status({"state": "tripped", "demo": {
        "name": "d", "state": "tripped", "reason": "velocity-pi: estop: operator (latched)", "repeat": 1,
        "runs_done": 1, "current": {"step": 0, "round": 0, "preset": "velocity-pi", "caption": "c"},
        "next": None, "steps": [{"preset": "velocity-pi", "caption": "c"}]}})
    text = demo_text(view)
    assert "TRIPPED" in text and "estop: operator (latched)" in text and "next: (end of the demo)" in text
