"""Plots that show the physics (issue 13.3): peak-detect per column, so that lab 2's load
oscillation near 108 rad/s (17 Hz) shows as a band at the console's 10 Hz refresh, where a
plot of the latest value per poll aliases it into a slow wander."""

from __future__ import annotations

import numpy as np

from console.app import ConsoleApp
from console.messages import StatusUpdate
from console.status import parse_status
from console.widgets.plots import SignalHistory, band_chart, nice
from runtime.channels import CHANNELS, INDEX
from runtime.envelope import Envelope

OSCILLATION_HZ = 17.2  # 108 rad/s
AMPLITUDE_RAD_S = 4.0
POLL_S = 0.1  # the console's refresh; with the loop's drain not in step with it


def statuses(seconds: float = 12.0) -> list[dict]:
    """What a console polling at 10 Hz receives of a run whose load velocity oscillates at 17 Hz
    about 50 rad/s: the latest row and the runtime's envelope, as the status carries them."""
    envelope, out = Envelope(), []
    period_s = 0.001
    for k in range(int(seconds / POLL_S)):
        t = (np.arange(100) + 100 * k) * period_s  # the 100 cycles since the last poll
        rows = np.zeros((len(t), len(CHANNELS)))
        rows[:, INDEX["time_s"]] = t
        rows[:, INDEX["load.velocity_rad_s"]] = 50 + AMPLITUDE_RAD_S * np.sin(2 * np.pi * OSCILLATION_HZ * t)
        envelope.on_rows(rows)
        latest = {"time_s": float(t[-1]), "load.velocity_rad_s": float(rows[-1, INDEX["load.velocity_rad_s"]])}
        out.append({"state": "running", "signals": latest, "envelope": envelope.as_status(),
                    "run": {"preset": "high-gain-paradox", "ended": False}})
    return out


def history_of(replies: list[dict], envelope: bool) -> list[tuple[float, float]]:
    history = SignalHistory()
    for reply in replies:
        view = parse_status(reply)
        if envelope:
            history.add_envelope(view.envelope)
        history.add(view.signals)
    return history.of("load.velocity_rad_s")


def test_every_column_holds_the_whole_swing_of_the_oscillation() -> None:
    bands = history_of(statuses(), envelope=True)
    assert len(bands) == 120
    for low, high in bands[1:]:  # each column spans more than a period of 58 ms: the full band
        assert low < 50 - 0.9 * AMPLITUDE_RAD_S and high > 50 + 0.9 * AMPLITUDE_RAD_S
    # without peak-detect the same polls alias the 17.2 Hz mode to 2 Hz: a wander, no band
    aliased = history_of(statuses(), envelope=False)
    assert all(low == high for low, high in aliased)


def test_the_chart_draws_the_oscillation_as_a_band_across_its_rows() -> None:
    bands = history_of(statuses(), envelope=True)
    rows = band_chart(bands, 70, 6)
    for x in range(1, 70):  # every column filled top to bottom: a band, not a line
        assert all(row[x] == "█" for row in rows[1:-1]), [row[x] for row in rows]


async def test_lab_2s_oscillation_is_visible_at_80x24_and_120x40() -> None:
    for size in ((80, 24), (120, 40)):
        app = ConsoleApp("/nonexistent.sock", link=False)
        async with app.run_test(size=size) as pilot:
            await pilot.press("2")
            for reply in statuses(seconds=8.0):  # one at a time: a newer status replaces a queued one
                app.post_message(StatusUpdate(parse_status(reply)))
                await pilot.pause()
            await pilot.pause(0.2)
            plot = app.query_one("#plot-2")  # load vel
            assert plot.display and plot.region.height >= 3
            chart = plot.plain().splitlines()[1:]
            assert len(chart) == plot.region.height - 1  # the plot uses the height it has
            full = sum(line.count("█") for line in chart[1:-1])
            assert full > 0.9 * 60 * max(len(chart) - 2, 1), chart  # a band over the middle rows
            assert "ref pos" not in app.query_one("#plot-0").plain()
            head = plot.plain().splitlines()[0]
            assert "load vel  rad/s" in head and "last " in head


def test_ranges_read_as_numbers() -> None:
    assert nice(-8.661e-12) == "+0" and nice(108.25) == "+108.2" and nice(-0.0123) == "-0.0123"
