"""A typed, tolerant reading of the runtime's `status` reply, for the screens.

The runtime's status is a JSON object that grows as the runtime does (other parts
may add interlocks or a heartbeat); every field is read defensively so that an
older or newer runtime still shows what it carries. Nothing here talks to the runtime.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

SNAPSHOT_SIGNALS = {  # live snapshot slot -> channel name, when `signals` is absent
    "motor_position_rad": "motor.position_rad",
    "motor_velocity_rad_s": "motor.velocity_rad_s",
    "load_position_rad": "load.position_rad",
    "load_velocity_rad_s": "load.velocity_rad_s",
    "twist_rad": "shaft.twist_rad",
}


@dataclass(frozen=True)
class InterlockRow:
    """One interlock as the status reports it: its name, its state, a detail line."""

    name: str
    state: str
    detail: str = ""
    value: float | None = None  # the live value, in `unit` (None: not measured outside the loop)
    limit: float | None = None
    margin: float | None = None  # limit - value; negative beyond
    unit: str = ""
    time_s: float | None = None  # run time of its trip
    words: str = ""  # its trip in words with units


@dataclass(frozen=True)
class Tunable:
    """A live-tunable parameter: current value and bounds (units as in the preset)."""

    path: str
    value: float | None
    min: float
    max: float


@dataclass(frozen=True)
class StatusView:
    """What the screens show of one status reply."""

    connected: bool
    error: str | None = None
    state: str = "unknown"
    rig: str = ""
    period_s: float | None = None  # the loop period, which bounds tunable frequencies
    preset: str | None = None
    run_ended: bool = True
    run_time_s: float = 0.0
    duration_s: float = 0.0
    torque_on: bool = False
    loop_alive: bool = False
    fault: str | None = None
    signals: dict[str, float] = field(default_factory=dict)
    timing: dict[str, Any] = field(default_factory=dict)
    realtime: dict[str, Any] = field(default_factory=dict)
    interlocks: tuple[InterlockRow, ...] = ()
    first_fault: str | None = None
    log: tuple[str, ...] = ()
    tunables: tuple[Tunable, ...] = ()
    save: str | None = None
    viewer_url: str | None = None
    on_console_detach: str = "safe_stop"  # the run's policy when its tmux/screen session has no client
    demo: dict[str, Any] | None = None  # the runtime's demo, as runtime/demo/runner.py reports it
    envelope: dict[str, Any] | None = None  # min/max per bucket of run time (runtime/envelope.py)
    result: dict[str, Any] | None = None  # the ended run's summary (status run.result)
    trips: tuple[dict[str, Any], ...] = ()  # this latch's trips, first first (runtime/interlock_table.py)

    @property
    def trip_reason(self) -> str | None:
        """The first fault in words with units (the runtime's), else the older text."""
        if self.trips and self.trips[0].get("words"):
            return str(self.trips[0]["words"])
        return self.first_fault

    @property
    def progress(self) -> float:
        """Share of the run done, 0..1."""
        if self.duration_s <= 0:
            return 0.0
        return min(max(self.run_time_s / self.duration_s, 0.0), 1.0)

    @property
    def tripped(self) -> bool:
        return self.state == "tripped"


def disconnected(error: str) -> StatusView:
    """The view while no runtime answers."""
    return StatusView(connected=False, error=error)


def parse_status(status: dict[str, Any]) -> StatusView:
    """Read a status reply into a `StatusView`; unknown or missing fields are tolerated."""
    live = status.get("live") or {}
    run = status.get("run") or {}
    recording = status.get("recording") or {}
    return StatusView(
        connected=True, state=str(status.get("state", "unknown")), rig=str(status.get("rig", "")),
        period_s=_num(status.get("period_s")) or None,
        preset=run.get("preset"), run_ended=bool(run.get("ended", True)),
        run_time_s=_num(live.get("run_time_s")), duration_s=_num(live.get("run_duration_s")),
        torque_on=bool(live.get("torque_on")), loop_alive=bool(status.get("loop_alive")),
        fault=status.get("fault"), signals=_signals(status, live), timing=dict(status.get("timing") or {}),
        realtime=dict(status.get("realtime") or {}), interlocks=_interlocks(status.get("interlocks")),
        first_fault=_first_fault(status, run), log=tuple(str(x) for x in status.get("log") or ()),
        tunables=_tunables(status.get("tunable")), save=recording.get("save", run.get("save")),
        viewer_url=recording.get("viewer_url"),
        on_console_detach="continue" if status.get("on_console_detach") == "continue" else "safe_stop",
        demo=status.get("demo") if isinstance(status.get("demo"), dict) else None,
        trips=tuple(t for t in status.get("trips") or () if isinstance(t, dict)),
        envelope=status.get("envelope") if isinstance(status.get("envelope"), dict) else None,
        result=run.get("result") if isinstance(run.get("result"), dict) else None)


def _maybe_num(value: Any) -> float | None:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def _num(value: Any, default: float = 0.0) -> float:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else default


def _signals(status: dict[str, Any], live: dict[str, Any]) -> dict[str, float]:
    """The run's latest row (`signals`) over the loop's live snapshot; once the run has
    ended its last row is history and the snapshot, still written every cycle, is now."""
    snapshot = {channel: float(live[slot]) for slot, channel in SNAPSHOT_SIGNALS.items()
                if isinstance(live.get(slot), (int, float))}
    row = {name: float(value) for name, value in (status.get("signals") or {}).items()
           if isinstance(value, (int, float)) and not isinstance(value, bool)}
    if (status.get("run") or {}).get("ended", True):
        return {**row, **snapshot}
    return {**snapshot, **row}


def _interlocks(raw: Any) -> tuple[InterlockRow, ...]:
    """Interlocks as a list of objects or a mapping name -> state/object."""
    if isinstance(raw, dict):
        items = [({"name": k, **v} if isinstance(v, dict) else {"name": k, "state": v}) for k, v in raw.items()]
    elif isinstance(raw, list):
        items = [item for item in raw if isinstance(item, dict)]
    else:
        return ()
    return tuple(_interlock_row(item) for item in items)


def _interlock_row(item: dict[str, Any]) -> InterlockRow:
    name = str(item.get("name") or item.get("interlock") or "?")
    state = item.get("state")
    if state is None and "tripped" in item:
        state = "TRIPPED" if item["tripped"] else "ok"
    if state is None and "ok" in item:
        state = "ok" if item["ok"] else "TRIPPED"
    shown = ("enabled" if state else "disabled") if isinstance(state, bool) else str(state or "?")
    numbers = ("value", "limit", "margin", "time_s")
    skip = {"name", "interlock", "state", "tripped", "ok", "unit", "words", *numbers}
    detail = ", ".join(f"{k}={_short(v)}" for k, v in item.items() if k not in skip and v is not None)
    value, limit, margin, time_s = (_maybe_num(item.get(k)) for k in numbers)
    return InterlockRow(name, shown, detail, value, limit, margin, str(item.get("unit") or ""), time_s,
                        str(item.get("words") or ""))


def _short(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _first_fault(status: dict[str, Any], run: dict[str, Any]) -> str | None:
    explicit = status.get("first_fault")
    if isinstance(explicit, dict):
        return _describe_trip(explicit)
    if isinstance(explicit, str) and explicit:
        return explicit
    trips = run.get("trips") or []
    if trips and isinstance(trips[0], dict):
        return _describe_trip(trips[0])
    return status.get("fault") or None


def _describe_trip(trip: dict[str, Any]) -> str:
    text = trip.get("text")  # the runtime's words (Trip.record), a drive fault's code included
    if isinstance(text, str) and text:
        return text
    name = trip.get("interlock") or trip.get("name") or "?"
    value, threshold = trip.get("value"), trip.get("threshold")
    where = f"at t={_num(trip.get('time_s')):.3f} s (cycle {trip.get('cycle', '?')})"
    numbers = isinstance(value, (int, float)) and isinstance(threshold, (int, float))
    if numbers and name == "console_heartbeat":  # as runtime.safety.supervisor.Trip.describe says it
        return f"{name}: operator link silent for {value:.2f} s (limit {threshold:.2f} s) {where}"
    if numbers:
        return f"{name}: {value:.4g} beyond {threshold:.4g} {where}"
    return f"{name} {where}"


def _tunables(raw: Any) -> tuple[Tunable, ...]:
    if not isinstance(raw, dict):
        return ()
    out = []
    for path, spec in raw.items():
        if isinstance(spec, dict) and "min" in spec and "max" in spec:
            value = spec.get("value")
            out.append(Tunable(path, float(value) if isinstance(value, (int, float)) else None,
                               float(spec["min"]), float(spec["max"])))
    return tuple(out)
