"""Snapshots of the Run screen during a run, while braking after a trip, tripped at rest
and finished, at 80x24 and 120x40 (pytest-textual-snapshot; SVGs under __snapshots__/).

Deterministic: the runs are real headless runs on the simulated rig (fixed seed, as fast
as possible, a fault injected at 1.0 s of run time), played back into a console without
a link, one status per 0.1 s of run time (tests/console/replay.py); times of day, the
recording's folder, loop timing and the real-time mode are fixed. After a deliberate
change of the layout: `python -m pytest tests/console/test_run_snapshots.py --snapshot-update`."""

from __future__ import annotations

from pathlib import Path

import pytest

import console.app
from console.app import ConsoleApp
from console.messages import StatusUpdate
from console.status import parse_status
from tests.console.replay import RecordedRun, record

pytestmark = [pytest.mark.slow]

SIZES = [(80, 24), (120, 40)]

TRIP = "encoder_jump:axis=motor,value=1,at_s=1.0"
"""The fault: the motor encoder jumps by 1 rad at 1.0 s; the plausibility check trips, the
bench brakes to standstill."""

MOMENTS = {"running": ("tripping", 800), "braking": ("tripping", 1100), "tripped": ("tripping", None),
           "finished": ("finishing", None)}
"""Each snapshot: which run, and up to which cycle (None: its end)."""


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, RecordedRun]:
    folder = tmp_path_factory.mktemp("runs")
    return {"tripping": record(folder, "velocity-pi", ("duration_s=2.5",), (TRIP,)),
            "finishing": record(folder, "velocity-pi", ("duration_s=2",))}


@pytest.fixture(autouse=True)
def plain_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    """A UTF-8 colour terminal whatever the machine's, and the event log's time of day fixed."""
    for name in ("LC_ALL", "LC_CTYPE", "NO_COLOR"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("LANG", "C.UTF-8")
    monkeypatch.setenv("TERM", "xterm-256color")
    monkeypatch.setattr(console.app.time, "strftime", lambda fmt, *args: "12:00:00")


def test_the_moments_are_what_their_names_say(runs: dict[str, RecordedRun]) -> None:
    tripping = runs["tripping"]
    assert tripping.state_at(800) == "running" and tripping.state_at(1100) == "tripped"
    assert tripping.torque_on(1100), "braking: the supervisor still drives the bench to standstill"
    assert tripping.summary["tripped"] and not runs["finishing"].summary["tripped"]
    assert tripping.statuses(len(tripping.rows))[-1]["live"]["torque_on"] == 0.0


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
@pytest.mark.parametrize("moment", list(MOMENTS))
def test_run_screen(snap_compare, runs: dict[str, RecordedRun], moment: str, size: tuple[int, int]) -> None:
    name, until = MOMENTS[moment]
    run = runs[name]
    statuses = run.statuses(until or len(run.rows))
    app = ConsoleApp(Path("/nonexistent.sock"), link=False)

    async def played(pilot) -> None:
        await pilot.press("2")
        for status in statuses:  # one at a time: a newer status replaces a queued one
            app.post_message(StatusUpdate(parse_status(status)))
            await pilot.pause()
        await pilot.pause()

    assert snap_compare(app, terminal_size=size, run_before=played)
