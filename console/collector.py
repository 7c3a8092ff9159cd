"""The console's garbage collection, kept away from runs: starvation is not absence.

A full collection of the console's heap (Textual, the screens, the preset models)
holds the interpreter lock for 0.15-0.6 s on a busy machine. Every console thread
waits behind it, the heartbeat too, and a run tripped on `console_heartbeat` at the
same moment of every run. So: what is alive after the first draw is frozen (never
scanned again), automatic full collections are off, and the console collects fully
only while nothing moves, at most every `FULL_COLLECT_EVERY_S`. The young
generations are still collected automatically (a few ms each).
"""

from __future__ import annotations

import gc
import time
from typing import Callable

FULL_COLLECT_EVERY_S = 30.0
"""At rest, between full collections (s)."""

NO_AUTOMATIC_FULL = 1_000_000_000
"""Generation-2 threshold that automatic collection never reaches."""


def freeze_startup_objects() -> None:
    """Collect once, freeze what is alive, and leave full collections to `IdleCollector`."""
    gc.collect()
    gc.freeze()
    young, middle, _ = gc.get_threshold()
    gc.set_threshold(young, middle, NO_AUTOMATIC_FULL)


class IdleCollector:
    """Full collections only at rest.

    Args:
        every_s: at most one full collection per this many seconds.
        clock: monotonic seconds.
    """

    def __init__(self, every_s: float = FULL_COLLECT_EVERY_S, clock: Callable[[], float] = time.monotonic) -> None:
        self.every_s = every_s
        self.clock = clock
        self.last_s = clock()

    def tick(self, bench_moving: bool) -> bool:
        """Collect fully if the bench is at rest and the last full collection is old; True if it did."""
        now = self.clock()
        if bench_moving or now - self.last_s < self.every_s:
            return False
        gc.collect()
        self.last_s = self.clock()
        return True
