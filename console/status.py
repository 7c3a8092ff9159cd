"""A typed, tolerant reading of the runtime's `status` reply, for the screens.

The runtime's status is a JSON object that grows as the runtime does; it is read
through its model, declared once in runtime/ipc/status.py (`read_status`: a field that
does not validate is left out), so that an older or newer runtime still shows what it
carries. Nothing here talks to the runtime.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from runtime.ipc.status import InterlockStatus, RunStatus, StatusReply, TripRecord, read_status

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
    identification: dict[str, Any] | None = None  # an identification's outcome (status run.identification)
    identifying: bool = False  # its analysis is under way (status run.identification_pending)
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
    """Read a status reply into a `StatusView` through its model (runtime.ipc.status);
    missing fields read as their defaults, a field that does not validate is left out."""
    reply = read_status(status)
    run = reply.run or RunStatus()
    extra = run.model_extra or {}  # the parts of a run only some kinds have
    live = reply.live
    recording = reply.recording
    save = recording.save if recording is not None and "save" in recording.model_fields_set else run.save
    return StatusView(
        connected=True, state=reply.state, rig=reply.rig, period_s=float(reply.period_s or 0.0) or None,
        preset=run.preset, run_ended=run.ended,
        run_time_s=float(live.get("run_time_s", 0.0)), duration_s=float(live.get("run_duration_s", 0.0)),
        torque_on=bool(live.get("torque_on")), loop_alive=reply.loop_alive,
        fault=reply.fault, signals=_signals(reply, run), timing=dict(reply.timing),
        realtime=dict(reply.realtime), interlocks=tuple(_interlock_row(row) for row in reply.interlocks),
        first_fault=_first_fault(reply, run), log=tuple(reply.log),
        tunables=tuple(Tunable(path, None if t.value is None else float(t.value), float(t.min), float(t.max))
                       for path, t in reply.tunable.items()),
        save=save, viewer_url=recording.viewer_url if recording is not None else None,
        on_console_detach="continue" if reply.on_console_detach == "continue" else "safe_stop",
        demo=reply.demo, trips=tuple(t.model_dump(exclude_unset=True) for t in reply.trips),
        envelope=reply.envelope, result=run.result, identification=_dict(extra.get("identification")),
        identifying=extra.get("identification_pending") is True)


def _dict(value: Any) -> dict[str, Any] | None:
    return value if isinstance(value, dict) else None


def _signals(reply: StatusReply, run: RunStatus) -> dict[str, float]:
    """The run's latest row (`signals`) over the loop's live snapshot; once the run has
    ended its last row is history and the snapshot, still written every cycle, is now."""
    snapshot = {channel: float(reply.live[slot]) for slot, channel in SNAPSHOT_SIGNALS.items() if slot in reply.live}
    row = {name: float(value) for name, value in reply.signals.items()}
    if run.ended:
        return {**row, **snapshot}
    return {**snapshot, **row}


def _interlock_row(item: InterlockStatus) -> InterlockRow:
    state = item.state
    if state is None and item.tripped is not None:
        state = "TRIPPED" if item.tripped else "ok"
    if state is None and item.ok is not None:
        state = "ok" if item.ok else "TRIPPED"
    shown = ("enabled" if state else "disabled") if isinstance(state, bool) else str(state or "?")
    extra = item.model_extra or {}
    detail = ", ".join(f"{k}={_short(v)}" for k, v in extra.items() if v is not None)
    value, limit, margin, time_s = (None if v is None else float(v)
                                    for v in (item.value, item.limit, item.margin, item.time_s))
    return InterlockRow(item.name, shown, detail, value, limit, margin, item.unit or "", time_s, item.words or "")


def _short(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _first_fault(reply: StatusReply, run: RunStatus) -> str | None:
    explicit = reply.first_fault
    if isinstance(explicit, TripRecord):
        return _describe_trip(explicit)
    if explicit:
        return explicit
    if run.trips:
        return _describe_trip(run.trips[0])
    return reply.fault or None


def _describe_trip(trip: TripRecord) -> str:
    if trip.text:  # the runtime's words (Trip.record), a drive fault's code included
        return trip.text
    name = trip.interlock if trip.interlock != "?" else str((trip.model_extra or {}).get("name", "?"))
    value, threshold = trip.value, trip.threshold
    where = f"at t={float(trip.time_s or 0.0):.3f} s (cycle {'?' if trip.cycle is None else trip.cycle})"
    numbers = value is not None and threshold is not None
    if name == "estop":  # as runtime.safety.supervisor.Trip.describe says it
        return f"{name}: E-stop pressed {where}"
    if numbers and name == "console_heartbeat":  # as runtime.safety.supervisor.Trip.describe says it
        return f"{name}: operator link silent for {value:.2f} s (limit {threshold:.2f} s) {where}"
    if numbers:
        return f"{name}: {value:.4g} beyond {threshold:.4g} {where}"
    return f"{name} {where}"
