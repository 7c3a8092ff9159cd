"""Live plots from decimated status: one sparkline per signal, its value and range.

The history holds one sample per status poll (about 10 Hz), never full-rate data.
"""

from __future__ import annotations

from collections import deque

from rich.text import Text
from textual.widget import Widget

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


BLOCKS = " ▁▂▃▄▅▆▇█"
"""Eighth blocks: two rows of them give 16 levels per column."""


def strip_chart(data: list[float], width: int) -> tuple[str, str]:
    """A two-row strip chart of the last `width` samples, one column per sample, the
    newest on the right; scaled to the samples' own range (a flat signal sits low).

    Returns:
        (top row, bottom row), each exactly `width` characters.
    """
    shown = data[-width:] if width > 0 else []
    if not shown:
        return " " * width, " " * width
    low, high = min(shown), max(shown)
    span = high - low
    top, bottom = [], []
    for value in shown:
        level = 1 + round(15 * (value - low) / span) if span > 0 else 1
        bottom.append(BLOCKS[min(level, 8)])
        top.append(BLOCKS[max(level - 8, 0)])
    pad = " " * (width - len(shown))
    return pad + "".join(top), pad + "".join(bottom)


class PlotRow(Widget):
    """One signal in three lines: name, latest value and range; a two-row strip chart.

    Drawn as plain text of one style, refreshed without a layout pass: at 10 Hz with
    four of these the console stays well inside its CPU budget (Textual's Sparkline
    styles every cell and cost several times more)."""

    DEFAULT_CSS = """
    PlotRow { height: 3; }
    """

    def __init__(self, index: int) -> None:
        super().__init__(id=f"plot-{index}")
        self.channel = ""
        self.label = ""
        self.data: list[float] = []
        self.current: float | None = None

    def show(self, channel: str, label: str, data: list[float], current: float | None = None) -> None:
        """Plot `data`; the value shown is `current` (the bench now) or else the newest sample."""
        self.channel, self.label, self.data, self.current = channel, label, data, current
        self.refresh()

    def render(self) -> Text:
        width = self.size.width
        value = self.current if self.current is not None else (self.data[-1] if self.data else None)
        if self.data:
            head = (f"{self.label:<16}{value:>+10.4f}   "
                    f"range [{min(self.data):+.4g}, {max(self.data):+.4g}]")
        elif value is not None:
            head = f"{self.label:<16}{value:>+10.4f}"
        else:
            head = f"{self.label:<16}{'-':>10}"
        top, bottom = strip_chart(self.data, width)
        text = Text(head + "\n", style="bold")
        text.append(f"{top}\n{bottom}", style="green")
        return text
