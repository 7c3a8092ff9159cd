"""Helpers for driving the console with Pilot against a live runtime."""

from __future__ import annotations

import time
from typing import Callable

from textual.pilot import Pilot

from console.app import ConsoleApp


async def until(pilot: Pilot, predicate: Callable[[], bool], timeout_s: float = 15.0, what: str = "") -> None:
    """Let the app run until `predicate()` holds (status arrives at ~10 Hz)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        app = pilot.app
        assert time.monotonic() < deadline, (f"timed out waiting for {what or predicate}; state "
                                             f"{getattr(app, 'view', None)}; log {getattr(app, 'console_log', '')}")
        await pilot.pause(0.05)


async def connected(pilot: Pilot) -> None:
    app = pilot.app
    assert isinstance(app, ConsoleApp)
    await until(pilot, lambda: app.view.connected, what="the console to attach")


async def start(pilot: Pilot, preset: str, running: bool = True) -> None:
    """Pick a preset in the browser with the keyboard and start it with `s`; wait
    until the runtime has started it (and, if `running`, until the status says so)."""
    app = pilot.app
    assert isinstance(app, ConsoleApp)
    await connected(pilot)
    await pilot.press("1")
    browser = app.query_one("PresetsView")
    names = [e.name for e in browser.entries]
    await pilot.press("home", *["down"] * names.index(preset))
    assert browser.selected.name == preset
    await pilot.press("s")
    await until(pilot, lambda: logged(app, f"started {preset}"), what=f"{preset} started")
    if running:
        await until(pilot, lambda: app.view.state == "running" and app.view.preset == preset,
                    what=f"{preset} running")


def logged(app: ConsoleApp, words: str) -> bool:
    return any(words in line for line in app.console_log)
