"""When a run may end after torque off: the bench at rest, or a coasting time limit.

Torque off does not stop the bench: after a trip whose reaction is torque off at once
(a lost bus, the safe-stop ramp monitor), an abort, or a safe stop that ran into its
time limit, both masses coast on their friction. The run (and its recording) goes on
until both axes are at rest, so that the recording shows how the bench came to rest
and, as fast as possible, the next run does not start from a moving bench (between
runs the loop does not step the simulator).

At rest means: fresh readings (`Sensors.bus_ok`) with both axes below
`standstill_rad_s` for `dwell_s` in a row; a safe stop that ended at standstill has
dwelled already. Readings that do not change (a lost bus repeats the last frame) can
never show rest: then the run ends `timeout_s` after torque off, still torque off.
A frozen encoder reads zero speed on its axis; the other axis, coupled by the shaft,
still shows whether the bench moves.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

AT_REST = "at rest"
COAST_TIMEOUT = "coast timeout"


@dataclass
class Coast:
    """Counts, from torque off on, the cycles the bench has been still and has coasted."""

    standstill_rad_s: float
    dt_s: float
    timeout_s: float  # the rig's safe_stop_timeout_s: coasting lasts at most as long as braking may
    dwell_s: float = 0.1  # as the safe stop's: still this long means at rest, not passing zero
    still_cycles: int = 0
    coast_cycles: int = 0

    def begin(self, already_at_rest: bool) -> None:
        """Torque just went off; `already_at_rest`: a safe stop ended at standstill."""
        self.still_cycles = self._cycles(self.dwell_s) if already_at_rest else 0
        self.coast_cycles = 0

    def over(self, sensors: Any) -> str | None:
        """Call once per cycle with torque off: AT_REST, COAST_TIMEOUT, or None (go on)."""
        still = self.standstill_rad_s
        at_rest = (sensors.bus_ok and abs(sensors.motor_velocity_rad_s) < still
                   and abs(sensors.load_velocity_rad_s) < still)
        self.still_cycles = self.still_cycles + 1 if at_rest else 0
        if self.still_cycles >= self._cycles(self.dwell_s):
            return AT_REST
        self.coast_cycles += 1
        return COAST_TIMEOUT if self.coast_cycles >= self._cycles(self.timeout_s) else None

    @property
    def coast_s(self) -> float:
        return self.coast_cycles * self.dt_s

    def _cycles(self, duration_s: float) -> int:
        return max(1, round(duration_s / self.dt_s))
