"""Live plots from decimated status: one sparkline per signal, its value and range.

The history holds one sample per status poll (about 10 Hz), never full-rate data.
"""

from __future__ import annotations

from collections import deque

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Sparkline, Static

HISTORY_SAMPLES = 120
"""Samples kept per signal: 12 s at the console's 10 Hz refresh."""

PLOT_SETS: dict[str, tuple[tuple[str, str], ...]] = {
    "velocity": (("reference.velocity_rad_s", "ref vel  rad/s"), ("motor.velocity_rad_s", "motor vel rad/s"),
                 ("load.velocity_rad_s", "load vel  rad/s"), ("shaft.twist_rad", "twist    rad")),
    "position": (("reference.position_rad", "ref pos  rad"), ("motor.position_rad", "motor pos rad"),
                 ("load.position_rad", "load pos  rad"), ("shaft.twist_rad", "twist    rad")),
    "torque": (("motor.torque_cmd_nm", "motor cmd N*m"), ("load.torque_cmd_nm", "load cmd  N*m"),
               ("controller.torque_nm", "ctrl out  N*m"), ("error.velocity_rad_s", "vel err  rad/s")),
}
"""The signal groups the run view cycles through (channel, label with unit)."""


class SignalHistory:
    """The last `HISTORY_SAMPLES` values of every channel, one per new run sample."""

    def __init__(self, samples: int = HISTORY_SAMPLES) -> None:
        self.samples = samples
        self.values: dict[str, deque[float]] = {}
        self._last_time_s: float | None = None

    def clear(self) -> None:
        self.values.clear()
        self._last_time_s = None

    def add(self, signals: dict[str, float]) -> bool:
        """Append one sample if the run has moved on since the last; True if appended."""
        t = signals.get("time_s")
        if t is None or t == self._last_time_s:
            return False
        if self._last_time_s is not None and t < self._last_time_s:
            self.clear()  # a new run started
        self._last_time_s = t
        for name, value in signals.items():
            self.values.setdefault(name, deque(maxlen=self.samples)).append(value)
        return True

    def of(self, channel: str) -> list[float]:
        return list(self.values.get(channel, ()))


class PlotRow(Vertical):
    """One signal: a label line (name, latest, range) over a sparkline."""

    DEFAULT_CSS = """
    PlotRow { height: 3; }
    PlotRow > Static { height: 1; }
    PlotRow > Sparkline { height: 2; }
    """

    def __init__(self, index: int) -> None:
        super().__init__(id=f"plot-{index}")
        self.channel = ""

    def compose(self) -> ComposeResult:
        yield Static("", classes="plot-label")
        yield Sparkline([], summary_function=max)

    def show(self, channel: str, label: str, data: list[float]) -> None:
        self.channel = channel
        if data:
            text = f"{label:<16}{data[-1]:>+10.4f}   range [{min(data):+.4g}, {max(data):+.4g}]"
        else:
            text = f"{label:<16}{'-':>10}"
        self.query_one(Static).update(text)
        self.query_one(Sparkline).data = data
