"""A small shared-memory block between the runtime server and the loop process.

The server writes the console heartbeat time; the loop writes a live snapshot of
the bench every few cycles. Plain float64 slots, one writer each, no locks: a
reader may see a snapshot from two neighbouring cycles, which is harmless here.
"""

from __future__ import annotations

import secrets
import time

from runtime.telemetry.ring import Segment

FIELDS = (
    "heartbeat_s",  # server -> loop: time.monotonic() of the last console heartbeat
    "heartbeat_required",  # server -> loop: 1 when a console session must be kept alive
    "state",  # loop -> server: safety.supervisor state code
    "loop_cycle",
    "run_time_s",
    "run_duration_s",
    "motor_position_rad",
    "motor_velocity_rad_s",
    "load_position_rad",
    "load_velocity_rad_s",
    "twist_rad",
    "torque_on",
    "alive_s",  # loop -> server: time.monotonic() of the last snapshot
)
SLOT = {name: i for i, name in enumerate(FIELDS)}


class ControlBlock:
    """Named float64 slots in shared memory."""

    def __init__(self, segment: Segment, owner: bool) -> None:
        self._segment = segment
        self._owner = owner
        self.slots = segment.buf.cast("d")
        self.name = segment.name

    @classmethod
    def create(cls) -> ControlBlock:
        segment = Segment.create(f"mbctl_{secrets.token_hex(6)}", 8 * len(FIELDS))
        block = cls(segment, owner=True)
        for i in range(len(FIELDS)):
            block.slots[i] = 0.0
        block.slots[SLOT["heartbeat_s"]] = time.monotonic()
        return block

    @classmethod
    def attach(cls, name: str) -> ControlBlock:
        return cls(Segment.attach(name), owner=False)

    def __getitem__(self, field: str) -> float:
        return self.slots[SLOT[field]]

    def __setitem__(self, field: str, value: float) -> None:
        self.slots[SLOT[field]] = value

    def snapshot(self) -> dict[str, float]:
        return {name: self.slots[i] for i, name in enumerate(FIELDS)}

    def close(self) -> None:
        self.slots.release()
        self._segment.close()
        if self._owner:
            self._segment.unlink()
