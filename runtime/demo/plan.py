"""The pure part of a demo: which run comes next, and how long to rest before it.

Nothing here starts, sleeps or reads a clock: the runner asks `Playlist.next_run` for the
next entry and `DutyWindow.rest_before` for the rest it needs, with times it measured.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass

from runtime.demo.schema import Demo

HOUR_S = 3600.0


@dataclass(frozen=True)
class PlannedRun:
    """One run of the playlist: round (from 0), step index, repetition of that step."""

    round: int
    step: int
    repetition: int

    def label(self) -> str:
        return f"r{self.round + 1:03d}-s{self.step + 1:02d}" + (f"-{self.repetition + 1}" if self.repetition else "")


def playlist(demo: Demo) -> Iterator[PlannedRun]:
    """Every run in order: each step `repeat` times, the whole list `demo.repeat` times
    (`forever`: without end)."""
    round_ = 0
    while demo.repeat == "forever" or round_ < demo.repeat:
        for index, step in enumerate(demo.steps):
            for repetition in range(step.repeat):
                yield PlannedRun(round_, index, repetition)
        round_ += 1


def gap_after(demo: Demo, step: int) -> float:
    """The pause after a step: its own `pause_s`, and never less than the demo's `rest_s`."""
    return max(demo.rest_s, demo.steps[step].pause_s)


class DutyWindow:
    """Moving time in the last hour, and the rest a run needs to stay within the limit.

    Times are seconds on any one monotonic clock (the runner's: wall clock, or the
    simulated time of an as-fast-as-possible demo).
    """

    def __init__(self, moving_s_per_hour: float | None) -> None:
        self.limit_s = moving_s_per_hour
        self._runs: deque[tuple[float, float]] = deque()  # (start, end) of runs that moved

    def record(self, start_s: float, end_s: float) -> None:
        if end_s > start_s:
            self._runs.append((start_s, end_s))

    def moving_s(self, window_end_s: float) -> float:
        """Moving time in the hour that ends at `window_end_s`."""
        begin = window_end_s - HOUR_S
        return sum(max(0.0, min(end, window_end_s) - max(start, begin)) for start, end in self._runs)

    def rest_before(self, now_s: float, duration_s: float) -> float:
        """How long to wait from `now_s` so that a run of `duration_s` keeps every hour's
        moving time within the limit (0 when there is no limit or it fits now).

        Every recorded run ended by `now_s`, so the hour that matters is the one ending with
        the new run: before it, the new run's share grows at least as fast as older runs
        leave; after it, the new share stays or falls. The older runs' share of that hour
        only falls as the start moves later, so the first start that fits is found by bisection.
        """
        if self.limit_s is None:
            return 0.0
        self._forget(now_s)
        allowed = self.limit_s - duration_s  # what older runs may still hold of that hour
        if self.moving_s(now_s + duration_s) <= allowed + 1e-9:
            return 0.0
        low, high = now_s, max(end for _, end in self._runs) + HOUR_S  # by then all have left
        for _ in range(60):
            middle = 0.5 * (low + high)
            low, high = (low, middle) if self.moving_s(middle + duration_s) <= allowed + 1e-9 else (middle, high)
        return high - now_s

    def _forget(self, now_s: float) -> None:
        while self._runs and self._runs[0][1] <= now_s - HOUR_S:
            self._runs.popleft()
