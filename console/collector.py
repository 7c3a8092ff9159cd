"""The console's garbage collection, kept away from runs: starvation is not absence.

A full collection of the console's heap (Textual, the screens, the preset models)
holds the interpreter lock for 0.15-0.6 s on a busy machine. Every console thread
waits behind it, the heartbeat too, and a run tripped on `console_heartbeat` at the
same moment of every run. So: what is alive after the first draw is frozen (never
scanned again), automatic full collections are off, and the console collects fully
only while nothing moves, at most every `FULL_COLLECT_EVERY_S`. The young
generations are still collected automatically (a few ms each).

Even at rest a full collection is a silence: under load.py with a spinner on every core
(bench_presence) the ones at rest took 0.13-1.37 s, the heartbeat with them (a start
typed then waits for it, and the loop refuses a start whose heartbeat is missing). So
what survives a collection at rest is frozen too: the next one scans only what was
made since, not the plots' histories and Textual's caches again. What is frozen and
later dropped is still freed by its reference count; only a reference cycle among
frozen objects outlives its last use (the console's widgets live as long as it does).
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
        gc.freeze()  # the survivors are not scanned again (module docstring)
        self.last_s = self.clock()
        return True
