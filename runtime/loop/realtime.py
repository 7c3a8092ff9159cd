"""Real-time set-up of the loop process and sleeping until absolute deadlines.

Each measure is tried on its own and reported: a developer laptop or a container may
allow some of them and not others, and the run says which it got.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import time
from dataclasses import dataclass

_MCL_CURRENT, _MCL_FUTURE = 1, 2
_CLOCK_MONOTONIC, _TIMER_ABSTIME = 1, 1


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


_libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


@dataclass(frozen=True)
class RealtimeReport:
    """Which real-time measures the loop process obtained."""

    sched_fifo: bool
    priority: int
    cpu: int | None
    memory_locked: bool
    gc_frozen: bool
    notes: tuple[str, ...] = ()
    as_fast_as_possible: bool = False

    @property
    def mode(self) -> str:
        if self.as_fast_as_possible:
            return "as fast as possible (no deadlines)"
        got = [n for n, ok in (("SCHED_FIFO", self.sched_fifo), ("affinity", self.cpu is not None),
                               ("mlockall", self.memory_locked), ("gc frozen", self.gc_frozen)) if ok]
        return ", ".join(got) if got else "none (best effort)"

    def as_dict(self) -> dict[str, object]:
        return {"sched_fifo": self.sched_fifo, "priority": self.priority, "cpu": self.cpu,
                "memory_locked": self.memory_locked, "gc_frozen": self.gc_frozen,
                "mode": self.mode, "notes": list(self.notes)}


def enter_realtime(priority: int = 80, cpu: int | None = None) -> RealtimeReport:
    """Try SCHED_FIFO, CPU affinity, locked memory and a frozen GC; report each."""
    notes: list[str] = []
    fifo = _try(notes, "SCHED_FIFO", lambda: os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority)))
    chosen = cpu if cpu is not None else max(os.sched_getaffinity(0))
    pinned = _try(notes, "CPU affinity", lambda: os.sched_setaffinity(0, {chosen}))
    locked = _libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0
    if not locked:
        notes.append(f"mlockall refused: {os.strerror(ctypes.get_errno())}")
    gc.collect()
    gc.freeze()  # objects made so far are never scanned again
    gc.disable()  # the cycle makes no reference cycles; collect between runs instead
    return RealtimeReport(fifo, priority if fifo else 0, chosen if pinned else None, locked, True, tuple(notes))


def best_effort() -> RealtimeReport:
    """For as-fast-as-possible runs: no scheduling change, GC frozen for speed.

    A real-time run that may not use SCHED_FIFO still gets `enter_realtime`'s report
    of what was refused; this one is only for runs without deadlines."""
    gc.collect()
    gc.freeze()
    gc.disable()
    return RealtimeReport(False, 0, None, False, True, (), as_fast_as_possible=True)


def _try(notes: list[str], what: str, action) -> bool:
    try:
        action()
        return True
    except (OSError, ValueError) as exc:
        notes.append(f"{what} refused: {exc}")
        return False


def sleep_until(deadline_ns: int, spin_ns: int = 0, _ts: _Timespec = _Timespec()) -> None:
    """Sleep until an absolute CLOCK_MONOTONIC deadline (clock_nanosleep, TIMER_ABSTIME),
    so that lateness never accumulates from one cycle to the next.

    With `spin_ns` the sleep ends that much before the deadline and the rest is spent
    reading the clock (rig `realtime.spin_us`): the kernel's timer wake-up latency, large
    on a VM or a desktop kernel, then falls inside the spin instead of after the deadline."""
    _ts.tv_sec, _ts.tv_nsec = divmod(deadline_ns - spin_ns, 1_000_000_000)
    while _libc.clock_nanosleep(_CLOCK_MONOTONIC, _TIMER_ABSTIME, ctypes.byref(_ts), None) == 4:  # EINTR
        pass
    if spin_ns:
        while now_ns() < deadline_ns:
            pass


now_ns = time.monotonic_ns  # CLOCK_MONOTONIC, the same clock as sleep_until
