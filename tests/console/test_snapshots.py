"""Snapshots of the main screens at 80x24 and 120x40, attached to a fresh runtime at
rest (pytest-textual-snapshot; SVGs under __snapshots__/).

After a deliberate change of the layout, look at the report pytest prints, then
update the files with `python -m pytest tests/console/test_snapshots.py --snapshot-update`
and commit them. The presets are copied from the project's two shipped ones so that a
new preset elsewhere does not change these screens."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import console.app
from console.app import ConsoleApp
from console.link import Link
from console.status import parse_status
from runtime.config.load import presets_dir
from runtime.presets import load_preset
from tests.console.conftest import RuntimeProcess
from tests.console.pilot import until

pytestmark = [pytest.mark.slow]

SIZES = [(80, 24), (120, 40)]
SCREENS = {"presets": "1", "run": "2", "tune": "3", "health": "4"}


@pytest.fixture(scope="module")
def presets_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("presets")
    for name in ("position-cascade.yaml", "velocity-pi.yaml"):
        shutil.copy(presets_dir() / name, folder)
    return folder


def steady(status: dict) -> dict:
    """The status without what differs per machine and per poll: the real-time mode the
    machine grants (root or not), the heartbeat's age at the moment of the poll."""
    rows = [{**row, "value": None, "margin": None} if row.get("name") == "console_heartbeat" else row
            for row in status.get("interlocks") or []]
    return {**status, "interlocks": rows, "realtime": {"mode": "(this machine's)"}}


@pytest.fixture(autouse=True)
def plain_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same terminal on every machine: a UTF-8 locale, colour (the console draws in ASCII
    without the one and in black and white without the other)."""
    for name in ("LC_ALL", "LC_CTYPE", "NO_COLOR"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("LANG", "C.UTF-8")
    monkeypatch.setenv("TERM", "xterm-256color")
    # what depends on the clock or the machine's load: the event log's times, and a
    # heartbeat thread woken late on a busy machine (said in the log and a toast)
    monkeypatch.setattr(console.app.time, "strftime", lambda fmt, *args: "12:00:00")
    monkeypatch.setattr(console.app, "parse_status", lambda status: parse_status(steady(status)))
    monkeypatch.setattr(Link, "starved", property(lambda self: None, lambda self, value: None), raising=False)


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
@pytest.mark.parametrize("screen", list(SCREENS))
def test_screen(snap_compare, runtime_server: RuntimeProcess, presets_folder: Path, screen: str,
                size: tuple[int, int]) -> None:
    runtime_server.settle()
    assert runtime_server.status().get("run") is None, "the snapshots show a runtime that has run nothing"
    app = ConsoleApp(runtime_server.socket, presets_folder=presets_folder, save_dir=None, load_preset=load_preset)

    async def attached(pilot) -> None:
        await until(pilot, lambda: app.view.connected, what="the console to attach")
        await pilot.press(SCREENS[screen])
        await pilot.pause(0.3)

    assert snap_compare(app, terminal_size=size, run_before=attached)
