"""The `status` reply and its interlock list, declared once (pydantic, strict, finite).

The runtime checks every status it sends against `StatusReply` (runtime/daemon.py), the
console reads a status through it (`read_status`: console/status.py) and so do the shell
verbs (runtime/shell.py). A status grows as the runtime does: keys this model does not
name pass through (`extra="allow"`), and `read_status` leaves out a key it cannot read
instead of refusing the whole reply, so an older or newer runtime still shows the rest.

Imports only pydantic, the standard library and `runtime.errors`: the console imports it.
"""

from __future__ import annotations

import math
from typing import Any, Union

from pydantic import AliasChoices, BaseModel, ConfigDict, Field, ValidationError, field_validator

from runtime.errors import IpcError
from runtime.ipc.messages import FiniteNumber, describe

Number = FiniteNumber  # an int within the wire's range or a finite float; a boolean is no number


class Part(BaseModel):
    """Base of the status' parts: strict and finite, open to keys a newer runtime adds."""

    model_config = ConfigDict(strict=True, extra="allow", allow_inf_nan=False, frozen=True, defer_build=True)


class InterlockStatus(Part):
    """One interlock of docs/safety.md as the status lists it (runtime/interlock_table.py)."""

    name: str = Field("?", validation_alias=AliasChoices("name", "interlock"))
    state: Union[str, bool, None] = None  # armed / tripped / not applicable (a bool: enabled, older runtimes)
    value: Union[Number, None] = None  # the live value, in `unit`; None: not measured outside the loop
    limit: Union[Number, None] = None
    margin: Union[Number, None] = None  # limit - value; negative beyond
    unit: Union[str, None] = ""
    time_s: Union[Number, None] = None  # run time of its trip
    words: Union[str, None] = ""  # its trip in words with units
    tripped: Union[bool, None] = None  # older runtimes said tripped / ok instead of a state
    ok: Union[bool, None] = None


class TripRecord(Part):
    """One trip as `runtime.safety.supervisor.Trip.record` gives it, with `words` in the status."""

    interlock: str = "?"
    value: Union[Number, None] = None
    threshold: Union[Number, None] = None
    time_s: Union[Number, None] = None
    cycle: Union[int, None] = None
    text: Union[str, None] = None  # Trip.describe, a drive fault's code in words
    words: Union[str, None] = None  # runtime/interlock_table.py: trip_words


class RunStatus(Part):
    """The run that is (or was last) loaded; the loop's account of its end is merged in."""

    preset: Union[str, None] = None
    ended: bool = True
    save: Union[str, None] = None
    notes: list[str] = Field(default_factory=list)
    trips: list[TripRecord] = Field(default_factory=list)
    result: Union[dict[str, Any], None] = None  # the ended run's summary (runtime.summary.build_summary)


class TunableStatus(Part):
    """A live-tunable parameter: bounds and the current value (units as in the preset)."""

    min: Number
    max: Number
    value: Union[Number, None] = None


class RecordingStatus(Part):
    save: Union[str, None] = None
    viewer_url: Union[str, None] = None
    forwarding: bool = False


class RuntimeHeartbeat(Part):
    """The runtime's own heartbeat: the loop's cycle counter and the age of its snapshot."""

    loop_cycle: int = 0
    age_s: Union[Number, None] = None
    loop_alive: bool = False


class StatusReply(Part):
    """The result of `status` (runtime/loop_host.py: Runtime.status, runtime/daemon.py)."""

    state: str = "unknown"  # idle / running / stopping / tripped / loop_dead
    rig: str = ""
    period_s: Union[Number, None] = None  # the loop period, which bounds tunable frequencies
    loop_alive: bool = False
    fault: Union[str, None] = None
    realtime: dict[str, Any] = Field(default_factory=dict)
    live: dict[str, Number] = Field(default_factory=dict)  # the loop's snapshot (runtime/loop/control.py)
    log: list[str] = Field(default_factory=list)
    on_console_detach: str = "safe_stop"
    run: Union[RunStatus, None] = None
    signals: dict[str, Number] = Field(default_factory=dict)  # the run's latest row (runtime/livestatus.py)
    timing: dict[str, Any] = Field(default_factory=dict)
    envelope: Union[dict[str, Any], None] = None  # min/max per bucket of run time (runtime/envelope.py)
    tunable: dict[str, TunableStatus] = Field(default_factory=dict)
    recording: Union[RecordingStatus, None] = None
    runtime_heartbeat: Union[RuntimeHeartbeat, None] = None
    interlocks: list[InterlockStatus] = Field(default_factory=list)  # docs/safety.md's order
    trips: list[TripRecord] = Field(default_factory=list)  # this latch's, first first
    first_fault: Union[str, TripRecord, None] = None  # older runtimes
    last_estop: Union[dict[str, Any], None] = None
    demo: Union[dict[str, Any], None] = None  # runtime/demo/runner.py

    @field_validator("interlocks", mode="before")
    @classmethod
    def _interlocks_as_a_list(cls, raw: Any) -> Any:
        """Older runtimes sent a mapping name -> state or row: the same rows, in its order."""
        if isinstance(raw, dict):
            return [({"name": k, **v} if isinstance(v, dict) else {"name": k, "state": v}) for k, v in raw.items()]
        return raw


def finite_for_the_wire(status: dict[str, Any]) -> dict[str, Any]:
    """`status` with every non-finite number (a NaN the plant reported, an infinite torque a
    design asked for, a trip's value) said as null, and left out of `live`, whose values are
    numbers only: JSON has no NaN, and one such value must not turn the whole status,
    which then shows that very trip, into an error. Finite values are kept as they are."""
    return {key: (_finite_live(value) if key == "live" and isinstance(value, dict) else _finite(value))
            for key, value in status.items()}


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    return value


def _finite_live(live: dict[str, Any]) -> dict[str, Any]:
    return {key: value for key, value in live.items() if not (isinstance(value, float) and not math.isfinite(value))}


def checked_status(status: dict[str, Any]) -> dict[str, Any]:
    """The runtime's own status, checked against `StatusReply` before it is sent.

    Raises:
        IpcError: a field does not follow the model (a bug of the runtime); the message names it.
    """
    try:
        StatusReply.model_validate(status)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(part) for part in _data_path(status, err["loc"]))
        raise IpcError(f"the status does not follow runtime/ipc/status.py: {where!r} {err['msg']}, "
                       f"got {describe(err['input'])}") from None
    return status


def _data_path(data: Any, loc: tuple[Any, ...]) -> list[Any]:
    """The part of an error's location that is keys and indexes of the data (pydantic adds
    the tags of union members, e.g. 'function-plain[...]', after them)."""
    path = []
    for part in loc:
        if isinstance(data, dict) and part in data:
            data = data[part]
        elif isinstance(data, list) and isinstance(part, int) and part < len(data):
            data = data[part]
        elif isinstance(data, dict) and isinstance(part, str):
            path.append(part)  # a missing field (or a union member's tag): the last part named
            break
        else:
            break
        path.append(part)
    return path


MAX_DROPPED_KEYS = 64
"""`read_status` gives up after leaving out this many keys (a reply that is no status at all)."""


def read_status(raw: dict[str, Any]) -> StatusReply:
    """A status as its model, tolerantly: a key that does not validate is left out (and
    reads as its default), and a tunable or an interlock row that does not is dropped,
    so one odd field never hides the rest of the runtime's state."""
    data = dict(raw)
    if isinstance(data.get("interlocks"), dict):  # so that a row's error points into a list
        data["interlocks"] = StatusReply._interlocks_as_a_list(data["interlocks"])
    for _ in range(MAX_DROPPED_KEYS):
        try:
            return StatusReply.model_validate(data)
        except ValidationError as exc:
            _leave_out(data, exc)
    return StatusReply()


def _leave_out(data: dict[str, Any], exc: ValidationError) -> None:
    for err in exc.errors():
        loc = err["loc"]
        if not loc or loc[0] not in data:
            continue
        key, items = loc[0], data[loc[0]]
        if key in ("tunable", "interlocks") and len(loc) > 1 and isinstance(items, (dict, list)):
            kept = _without(items, loc[1])
            if len(kept) < len(items):
                data[key] = kept
                continue
        data.pop(key)


def _without(items: dict[str, Any] | list[Any], index: Any) -> dict[str, Any] | list[Any]:
    if isinstance(items, dict):
        return {k: v for k, v in items.items() if k != index}
    return [v for i, v in enumerate(items) if i != index]
