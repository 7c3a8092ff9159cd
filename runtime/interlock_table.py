"""Every interlock of docs/safety.md as the status reports it: state, live value, limit, margin,
and trips in words with units.

The server builds this at every status call from what it already holds (the effective
limits of the run, the decimated latest row, the heartbeat slot, the trips seen as events):
the loop is not asked, and nothing here runs in the cycle. A console shows the rows as they
come (console/views/health.py); it needs no knowledge of the interlocks.

Stdlib only; no textual, no rerun.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from runtime.safety.supervisor import EffectiveLimits


@dataclass(frozen=True)
class InterlockSpec:
    """One interlock: its trip name, what its value measures, and the unit of both."""

    name: str
    quantity: str
    unit: str


INTERLOCKS: tuple[InterlockSpec, ...] = (
    InterlockSpec("torque_saturation", "time at the torque limit", "s"),
    InterlockSpec("overspeed_motor", "motor speed", "rad/s"),
    InterlockSpec("overspeed_load", "load speed", "rad/s"),
    InterlockSpec("shaft_twist", "shaft twist", "rad"),
    InterlockSpec("position_soft_limit_motor", "motor predicted stop", "rad"),
    InterlockSpec("position_soft_limit_load", "load predicted stop", "rad"),
    InterlockSpec("following_error", "following error", "rad"),
    InterlockSpec("encoder_jump_motor", "motor encoder step", "rad"),
    InterlockSpec("encoder_jump_load", "load encoder step", "rad"),
    InterlockSpec("loop_overrun", "overruns in a row", "periods"),
    InterlockSpec("loop_stall", "gap between cycles", "s"),
    InterlockSpec("bus_frame_loss", "missed frames in a row", "frames"),
    InterlockSpec("drive_fault_motor", "motor drive fault code", ""),
    InterlockSpec("drive_fault_load", "load drive fault code", ""),
    InterlockSpec("non_finite_sensor", "non-finite measurement", ""),
    InterlockSpec("non_finite_command", "non-finite torque request", ""),
    InterlockSpec("console_heartbeat", "operator link silent", "s"),
    InterlockSpec("server_lost", "runtime server gone", ""),
    InterlockSpec("estop", "E-stop", ""),
    InterlockSpec("oscillation_twist", "twist peak of a growing window", "rad"),
    InterlockSpec("oscillation_chatter", "torque sign changes in a window", ""),
    InterlockSpec("internal_fault", "exception in the loop", ""),
)
"""In the order of docs/safety.md's table (tests/runtime/test_interlock_table.py holds them to it)."""

SPECS = {spec.name: spec for spec in INTERLOCKS}


def trip_words(trip: dict[str, Any]) -> str:
    """A trip record (`Trip.record`) in words with units, e.g. "E-stop pressed at 24.90 s"."""
    name = str(trip.get("interlock", "?"))
    t = _num(trip.get("time_s"))
    value, limit = _num(trip.get("value")), _num(trip.get("threshold"))
    if name == "estop":
        return f"E-stop pressed at {t:.2f} s"
    if name.startswith("drive_fault") or name.startswith("non_finite") or name in ("server_lost", "internal_fault"):
        text = str(trip.get("text") or name)  # a fault code in words (0x2310 continuous overcurrent)
        return text if text.startswith(name) else f"{name}: {text}"
    spec = SPECS.get(name, InterlockSpec(name, name, ""))
    unit = f" {spec.unit}" if spec.unit else ""
    return f"{name}: {spec.quantity} {value:.4g}{unit} beyond {limit:.4g}{unit} at {t:.2f} s"


@dataclass(frozen=True)
class TableInputs:
    """What the server knows at a status call.

    Attributes:
        limits: the run's effective limits (or the rig's, before any run).
        kind: the preset's kind (velocity, position, identify); None before any run.
        signals: the latest decimated row of the run (channel -> value).
        tripped: interlock name -> its trip record, for this latch (first and later faults).
        heartbeat_age_s: seconds since the console's last heartbeat, None when not required.
        wall_clock: False as fast as possible, where heartbeat and loop timing are off.
        period_s: the loop period.
    """

    limits: EffectiveLimits
    kind: str | None
    signals: dict[str, float | None]
    tripped: dict[str, dict[str, Any]]
    heartbeat_age_s: float | None
    wall_clock: bool
    period_s: float


Live = tuple[float | None, float | None]  # (live value, limit); None: not measured / no limit


def _abs(signals: dict[str, float | None], channel: str) -> float | None:
    value = signals.get(channel)
    return abs(value) if isinstance(value, (int, float)) else None


def _soft_limit(lim: EffectiveLimits, signals: dict[str, float | None], axis: str) -> Live | None:
    if lim.position_min_rad is None and lim.position_max_rad is None:
        return None
    position = signals.get(f"{axis}.position_rad")
    bounds = [b for b in (lim.position_min_rad, lim.position_max_rad) if b is not None]
    if not isinstance(position, (int, float)):
        return None, min(bounds, key=abs)
    return position, min(bounds, key=lambda b: abs(b - position))


def _live(spec: InterlockSpec, x: TableInputs) -> Live | None:
    """(value, limit) of one interlock, or None where it does not apply to this run."""
    lim, s = x.limits, x.signals
    identify = x.kind == "identify"
    rules: dict[str, Callable[[], Live | None]] = {
        "torque_saturation": lambda: (None, lim.torque_saturation_trip_s),
        "overspeed_motor": lambda: (_abs(s, "motor.velocity_rad_s"), lim.overspeed_rad_s),
        "overspeed_load": lambda: (_abs(s, "load.velocity_rad_s"), lim.overspeed_rad_s),
        "shaft_twist": lambda: (_abs(s, "shaft.twist_rad"), lim.twist_limit_rad),
        "position_soft_limit_motor": lambda: _soft_limit(lim, s, "motor"),
        "position_soft_limit_load": lambda: _soft_limit(lim, s, "load"),
        "following_error": lambda: None if identify else (None, lim.following_error_min_rad),
        "encoder_jump_motor": lambda: (None, lim.encoder_max_step_rad or 2 * lim.overspeed_rad_s * x.period_s),
        "encoder_jump_load": lambda: (None, lim.encoder_max_step_rad or 2 * lim.overspeed_rad_s * x.period_s),
        "loop_overrun": lambda: (None, float(lim.overrun_trip_count)) if x.wall_clock else None,
        "loop_stall": lambda: (None, lim.stall_trip_s) if x.wall_clock else None,
        "bus_frame_loss": lambda: (None, float(lim.bus_miss_trip_count)),
        "console_heartbeat": lambda: (x.heartbeat_age_s, lim.heartbeat_timeout_s)
        if x.wall_clock and x.heartbeat_age_s is not None else None,
        "oscillation_twist": lambda: None if identify else (None, lim.oscillation_floor_rad),
        "oscillation_chatter": lambda: None if identify else (None, float(lim.chatter_sign_changes)),
    }
    rule = rules.get(spec.name)
    return rule() if rule is not None else (None, None)


def interlock_rows(x: TableInputs) -> list[dict[str, Any]]:
    """One row per interlock of `INTERLOCKS`: name, state (armed / tripped / not applicable),
    value, limit, margin (limit - value, in the unit; negative beyond), unit, and the
    trip's time and words for a tripped one."""
    rows = []
    for spec in INTERLOCKS:
        live = _live(spec, x)
        value, limit = live if live is not None else (None, None)
        row: dict[str, Any] = {"name": spec.name, "state": "armed" if live is not None else "not applicable",
                               "value": value, "limit": limit, "unit": spec.unit,
                               "margin": _margin(spec.name, value, limit, x.limits)}
        trip = x.tripped.get(spec.name)
        if trip is not None:
            row.update(state="tripped", time_s=_num(trip.get("time_s")), words=trip_words(trip))
        rows.append(row)
    return rows


def _margin(name: str, value: float | None, limit: float | None, lim: EffectiveLimits) -> float | None:
    """How far the value is from tripping, in its unit; negative beyond the limit."""
    if value is None or limit is None:
        return None
    if name.startswith("position_soft_limit"):  # inside [min, max]: the distance to the nearer bound
        low = value - lim.position_min_rad if lim.position_min_rad is not None else float("inf")
        high = lim.position_max_rad - value if lim.position_max_rad is not None else float("inf")
        return min(low, high)
    return limit - value


def _num(value: Any) -> float:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else 0.0
