"""The plant backend interface: what the loop needs from a bench, real or simulated.

A backend is the hardware component of ros2_control's split: a lifecycle
(`open` / `enable` / `disable` / `close`), `read` of the sensors at the start of a
cycle and `write` of both torque commands at its end. Everything is in SI units
(rad, rad/s, N*m); drive units exist only inside a backend.

Sign conventions: positive torque accelerates an axis in its positive direction;
the shaft twist is motor angle minus load angle.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable


@dataclass(slots=True)
class Sensors:
    """What a backend measures each cycle; filled in place by `PlantBackend.read`.

    Mutable and reused cycle after cycle so that the loop allocates no new object.
    """

    motor_position_rad: float = 0.0
    motor_velocity_rad_s: float = 0.0
    motor_torque_nm: float = 0.0  # torque actual reported by the drive
    load_position_rad: float = 0.0
    load_velocity_rad_s: float = 0.0
    load_torque_nm: float = 0.0
    bus_ok: bool = True  # EtherCAT working counter as expected (always True on the simulator)
    drive_fault_code: int = 0  # CiA 402 0x603F error code, 0 when no drive reports a fault
    # (the motor-side drive, axis 1; since the safety interlocks also the load-side one:)
    load_drive_fault_code: int = 0  # 0x603F of the load-side drive (axis 2), 0 when no fault
    bus_misses_in_row: int = 0  # EtherCAT: missed exchanges in a row (inputs held), for the status


# How a backend reports faults to the safety supervisor (runtime/safety/interlocks.py),
# every cycle through the `Sensors` it fills in `read`:
#   bus_ok = False         the cycle's data exchange was incomplete (EtherCAT: working
#                          counter below the expected value, or the frame was lost). The
#                          other fields then hold the previous cycle's values. One miss
#                          holds the torques; limits.bus_miss_trip_count in a row trip.
#   drive_fault_code != 0  the motor-side drive reports a fault (0x6041 bit 3) with this
#                          0x603F code; load_drive_fault_code the same for the load side.
#                          Any nonzero code trips: that axis is off, the other safe-stops.
# A backend sets these on every read (back to True / 0 when healthy); it never raises
# for them, so that the supervisor, not an exception, decides the reaction.


@dataclass(frozen=True, slots=True)
class BackendStatus:
    """A snapshot of a backend's health, for status replies and the recording."""

    kind: str  # "sim" or "ethercat"
    opened: bool
    enabled: bool
    detail: str = ""  # one line for the operator, e.g. "2 drives in OP"
    counters: dict[str, int] = field(default_factory=dict)


@runtime_checkable
class PlantBackend(Protocol):
    """A two-axis plant: motor 1 drives the motor side, motor 2 the load side."""

    period_s: float

    def open(self) -> None:
        """Bring the backend up (bus, drives or simulator state) with torque off.

        Raises:
            BackendError: the backend cannot be brought up; the message says why.
        """

    def enable(self) -> None:
        """Enable both power stages; commands written before this are ignored."""

    def disable(self) -> None:
        """Torque off on both axes (STO-like in software). Safe to call at any time."""

    def read(self, into: Sensors) -> None:
        """Fill `into` with the measurements at the start of the current cycle."""

    def write(self, motor_torque_nm: float, load_torque_nm: float) -> None:
        """Send both torque commands; ends the current cycle."""

    def status(self) -> BackendStatus:
        """Return a snapshot of the backend's health."""

    def close(self) -> None:
        """Torque off and release every resource. Safe to call twice."""
