"""Fault injection: a layer between the loop and a plant backend, for tests and teaching.

`FaultInjector` wraps any `PlantBackend` and, while a fault is active, alters what
`read` reports or what `write` sends, the way a real fault would:

| kind | what happens | value |
|---|---|---|
| encoder_freeze | the axis' position stops changing, its velocity reads 0 | - |
| encoder_jump | the axis' position jumps by `value` and stays offset | rad |
| encoder_sign_flip | position and velocity mirrored about where they were | - |
| external_torque | a torque on the axis' mass, outside the drive (simulator only) | N*m |
| added_delay | both torque commands reach the drives `value` later | s |
| loop_stall | the next `read` blocks for `value` seconds (a real stall) | s |
| drive_fault | the axis' drive reports 0x603F = `value` and applies no torque | code |
| bus_loss | `bus_ok` False, the previous readings repeated (frame loss) | - |

`unstable_gains` and `heartbeat_loss` are injected above the backend (loop and server).
With no fault active or scheduled, `read` and `write` are the wrapped backend's own
bound methods: the injection layer costs nothing per cycle.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, replace
from typing import Any

from runtime.backends.base import BackendStatus, PlantBackend, Sensors
from runtime.errors import CommandRefused

BACKEND_FAULTS = ("encoder_freeze", "encoder_jump", "encoder_sign_flip", "external_torque",
                  "added_delay", "loop_stall", "drive_fault", "bus_loss")
LOOP_FAULTS = ("unstable_gains",)  # applied by the loop to the running chain
# the server stops relaying heartbeats now; with at_s the loop ignores them from that run time on
SERVER_FAULTS = ("heartbeat_loss",)
FAULT_KINDS = BACKEND_FAULTS + LOOP_FAULTS + SERVER_FAULTS
AXES = ("motor", "load")
NEEDS_VALUE = {"encoder_jump": (-100.0, 100.0), "external_torque": (-10.0, 10.0), "added_delay": (1e-6, 1.0),
               "loop_stall": (1e-6, 10.0), "drive_fault": (1.0, 65535.0), "unstable_gains": (0.0, 1000.0)}
DEFAULT_VALUE = {"drive_fault": 0x2310, "unstable_gains": 2.0}


@dataclass(frozen=True)
class FaultSpec:
    """One fault to inject.

    Attributes:
        kind: one of FAULT_KINDS.
        axis: "motor" or "load" (ignored where a fault concerns both).
        value: the fault's size in the unit of its kind (see the module table).
        at_s: run time at which it starts; None: now.
        duration_s: how long it lasts; None: until cleared (a loop stall lasts once).
    """

    kind: str
    axis: str = "motor"
    value: float = 0.0
    at_s: float | None = None
    duration_s: float | None = None

    def describe(self) -> str:
        parts = [self.kind, f"axis={self.axis}"]
        if self.kind in NEEDS_VALUE:
            parts.append(f"value={self.value:g}")
        if self.at_s is not None:
            parts.append(f"at_s={self.at_s:g}")
        if self.duration_s is not None:
            parts.append(f"duration_s={self.duration_s:g}")
        return " ".join(parts)


def make_fault(kind: Any, axis: Any = "motor", value: Any = None, at_s: Any = None,
               duration_s: Any = None) -> FaultSpec:
    """A validated FaultSpec.

    Raises:
        CommandRefused: an unknown kind or axis, a value of the wrong type, not finite
            or out of its range; the message says what is allowed.
    """
    if kind not in FAULT_KINDS:
        raise CommandRefused(f"inject: unknown fault {kind!r}; allowed: {', '.join(FAULT_KINDS)}")
    if axis not in AXES:
        raise CommandRefused(f"inject {kind}: axis must be one of {', '.join(AXES)}, got {axis!r}")
    if value is None:
        value = DEFAULT_VALUE.get(kind, 0.0)
        if kind in NEEDS_VALUE and kind not in DEFAULT_VALUE:
            low, high = NEEDS_VALUE[kind]
            raise CommandRefused(f"inject {kind}: needs value in [{low:g}, {high:g}]")
    value = _number(value, f"inject {kind}: value")
    if kind in NEEDS_VALUE:
        low, high = NEEDS_VALUE[kind]
        if not low <= value <= high:
            raise CommandRefused(f"inject {kind}: value {value!r} outside [{low:g}, {high:g}]")
    if kind == "drive_fault" and value != int(value):
        raise CommandRefused(f"inject drive_fault: value must be an integer error code, got {value!r}")
    for name, given in (("at_s", at_s), ("duration_s", duration_s)):
        if given is not None and not 0.0 <= _number(given, f"inject {kind}: {name}") <= 3600.0:
            raise CommandRefused(f"inject {kind}: {name} must lie in [0, 3600] s, got {given!r}")
    return FaultSpec(kind, axis, float(value), None if at_s is None else float(at_s),
                     None if duration_s is None else float(duration_s))


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CommandRefused(f"{what} must be a finite number, got {value!r}")
    return float(value)


def parse_fault(text: str) -> FaultSpec:
    """`KIND[:key=value,...]` as given to `--inject`, e.g. `encoder_jump:axis=load,value=0.5,at_s=1`."""
    kind, _, rest = text.strip().partition(":")
    fields: dict[str, Any] = {}
    for item in filter(None, (part.strip() for part in rest.split(","))):
        key, sep, raw = item.partition("=")
        if not sep or key not in ("axis", "value", "at_s", "duration_s"):
            raise CommandRefused(f"--inject {text!r}: {item!r} is not one of axis=, value=, at_s=, duration_s=")
        if key == "axis":
            fields[key] = raw
        else:
            try:
                fields[key] = float(int(raw, 0)) if key == "value" and raw.lower().startswith("0x") else float(raw)
            except ValueError:
                raise CommandRefused(f"--inject {text!r}: {key}={raw!r} is not a number") from None
    return make_fault(kind, **fields)


@dataclass
class _Active:
    spec: FaultSpec
    remaining: int  # cycles left, -1: until cleared
    anchor_rad: float = math.nan  # freeze / sign flip: the position when it began
    anchor_rad_s: float = 0.0


class FaultInjector:
    """A `PlantBackend` that passes everything to `inner`, altered by the active faults."""

    def __init__(self, inner: PlantBackend) -> None:
        self.inner = inner
        self.period_s = inner.period_s
        self.active: list[_Active] = []
        self.scheduled: list[FaultSpec] = []  # at_s in run time, started by `tick`
        self.injected = 0
        self._delay: deque[tuple[float, float]] = deque()
        self._last = Sensors()
        self._scratch = Sensors()
        self._rebind()

    def __getattr__(self, name: str) -> Any:
        """A backend's optional capabilities (the EtherCAT drives' `reset_faults`) pass through."""
        if name == "inner":  # not set yet: no recursion while constructing
            raise AttributeError(name)
        return getattr(self.inner, name)

    # -- control (between cycles) ---------------------------------------------------------

    def inject(self, spec: FaultSpec, now_s: float) -> list[FaultSpec]:
        """Start `spec` now, or schedule it for run time `spec.at_s` if that is later;
        returns the faults started now."""
        if spec.kind not in BACKEND_FAULTS:
            raise CommandRefused(f"{spec.kind} is not a backend fault ({', '.join(BACKEND_FAULTS)})")
        if spec.kind == "external_torque" and not hasattr(self.inner, "set_external_torque"):
            raise CommandRefused("external_torque needs the simulator backend")
        started = []
        if spec.at_s is not None and spec.at_s > now_s:
            self.scheduled.append(spec)
        else:  # between cycles: the next tick counts down before the fault's first cycle
            self._start(spec, extra_cycles=1)
            started.append(spec)
        self._rebind()
        return started

    def clear(self) -> None:
        """End every fault, scheduled or active."""
        self.scheduled.clear()
        for fault in list(self.active):
            self._end(fault)
        self._rebind()

    def tick(self, run_time_s: float) -> list[FaultSpec]:
        """Start the scheduled faults that are due (the loop calls this once per cycle
        while something is scheduled) and count down the active ones; returns those started."""
        for fault in list(self.active):  # count down first: a fault lasts `remaining` whole cycles
            if fault.remaining > 0:
                fault.remaining -= 1
                if fault.remaining == 0:
                    self._end(fault)
        due = [spec for spec in self.scheduled if spec.at_s is not None and spec.at_s <= run_time_s]
        for spec in due:
            self.scheduled.remove(spec)
            self._start(spec)
        if due or not self.busy:
            self._rebind()
        return due

    @property
    def busy(self) -> bool:
        return bool(self.active or self.scheduled)

    def _start(self, spec: FaultSpec, extra_cycles: int = 0) -> None:
        cycles = -1 if spec.duration_s is None else max(1, round(spec.duration_s / self.period_s)) + extra_cycles
        fault = _Active(replace(spec, at_s=None), cycles)
        self.active.append(fault)
        self.injected += 1
        if spec.kind == "external_torque":
            self._apply_external()

    def _end(self, fault: _Active) -> None:
        self.active.remove(fault)
        if fault.spec.kind == "external_torque":
            self._apply_external()
        if fault.spec.kind == "added_delay" and not self._has("added_delay"):
            self._delay.clear()

    def _has(self, kind: str) -> bool:
        return any(f.spec.kind == kind for f in self.active)

    def _apply_external(self) -> None:
        motor = sum(f.spec.value for f in self.active if f.spec.kind == "external_torque" and f.spec.axis == "motor")
        load = sum(f.spec.value for f in self.active if f.spec.kind == "external_torque" and f.spec.axis == "load")
        self.inner.set_external_torque(motor, load)  # type: ignore[attr-defined]

    def _rebind(self) -> None:
        # no fault: the inner backend's own bound methods, no wrapper on the cycle
        self.read = self._faulty_read if self.busy else self.inner.read  # type: ignore[method-assign]
        self.write = self._faulty_write if self.busy else self.inner.write  # type: ignore[method-assign]

    # -- the cycle (only while a fault is active or scheduled) ---------------------------

    def _faulty_read(self, into: Sensors) -> None:
        bus_lost = self._has("bus_loss")
        if bus_lost:  # a lost frame: the previous readings again, flagged
            self.inner.read(self._scratch)  # the plant's reading is lost with the frame
            self._copy(self._last, into)
            into.bus_ok = False
        else:
            self.inner.read(into)
            for fault in self.active:
                self._alter(fault, into)
            self._copy(into, self._last)
        for fault in [f for f in self.active if f.spec.kind == "loop_stall"]:
            time.sleep(fault.spec.value)  # a real stall of the loop: the cycle's wall-clock gap
            self.active.remove(fault)

    def _alter(self, fault: _Active, s: Sensors) -> None:
        kind, axis = fault.spec.kind, fault.spec.axis
        pos, vel = f"{axis}_position_rad", f"{axis}_velocity_rad_s"
        if kind == "encoder_jump":
            setattr(s, pos, getattr(s, pos) + fault.spec.value)
        elif kind in ("encoder_freeze", "encoder_sign_flip"):
            if math.isnan(fault.anchor_rad):
                fault.anchor_rad = getattr(s, pos)
            if kind == "encoder_freeze":
                setattr(s, pos, fault.anchor_rad)
                setattr(s, vel, 0.0)
            else:
                setattr(s, pos, 2.0 * fault.anchor_rad - getattr(s, pos))
                setattr(s, vel, -getattr(s, vel))
        elif kind == "drive_fault":
            if axis == "motor":
                s.drive_fault_code = int(fault.spec.value)
            else:
                s.load_drive_fault_code = int(fault.spec.value)

    @staticmethod
    def _copy(source: Sensors, target: Sensors) -> None:
        for name in Sensors.__slots__:
            setattr(target, name, getattr(source, name))

    def _faulty_write(self, motor_torque_nm: float, load_torque_nm: float) -> None:
        for fault in self.active:
            if fault.spec.kind == "drive_fault":  # a faulted drive applies no torque
                if fault.spec.axis == "motor":
                    motor_torque_nm = 0.0
                else:
                    load_torque_nm = 0.0
        delay = next((f.spec.value for f in self.active if f.spec.kind == "added_delay"), 0.0)
        if delay > 0.0:
            self._delay.append((motor_torque_nm, load_torque_nm))
            cycles = max(1, round(delay / self.period_s))
            motor_torque_nm, load_torque_nm = self._delay.popleft() if len(self._delay) > cycles else (0.0, 0.0)
        self.inner.write(motor_torque_nm, load_torque_nm)

    # -- lifecycle: the inner backend rebinds its own methods, so bind again after each ---

    def open(self) -> None:
        self.inner.open()
        self._rebind()

    def enable(self) -> None:
        self.inner.enable()
        self._rebind()

    def disable(self) -> None:
        self.inner.disable()
        self._delay.clear()  # commands in flight are dropped with the torque
        self._rebind()

    def close(self) -> None:
        self.clear()
        self.inner.close()

    def status(self) -> BackendStatus:
        inner = self.inner.status()
        counters = {**inner.counters, "faults_injected": self.injected, "faults_active": len(self.active)}
        detail = inner.detail + (f"; injected: {', '.join(f.spec.describe() for f in self.active)}"
                                 if self.active else "")
        return BackendStatus(inner.kind, inner.opened, inner.enabled, detail, counters)

    def read(self, into: Sensors) -> None:  # replaced per instance by `_rebind`
        self.inner.read(into)

    def write(self, motor_torque_nm: float, load_torque_nm: float) -> None:  # replaced by `_rebind`
        self.inner.write(motor_torque_nm, load_torque_nm)
