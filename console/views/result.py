"""The run's result on the Run screen once it has ended: finished or tripped, the step
metrics, the lesson's numbers, and where the recording is with the command to open it.
The numbers are the runtime's (status `run.result`, runtime.summary.build_summary)."""

from __future__ import annotations

from typing import Any

from console.status import StatusView


def _fmt(value: Any, unit: str = "") -> str:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return "-"
    return f"{value:.4g}{' ' + unit if unit else ''}"


def _lesson_value(value: Any) -> str:
    if isinstance(value, list):
        return ", ".join(_lesson_value(v) for v in value[:6]) + (" ..." if len(value) > 6 else "")
    if isinstance(value, dict):
        return "(" + " ".join(f"{k}={_fmt(v)}" for k, v in value.items()) + ")"
    return _fmt(value)


def _as_typed(value: Any) -> str:
    """An override's value as it is typed (YAML): null, true, 20."""
    if value is None or isinstance(value, bool):
        return {None: "null", True: "true", False: "false"}[value]
    return str(value)


def _unit_of(name: str) -> str:
    """The unit a lesson metric's name ends with (motor_steady_error_rad_s -> rad/s)."""
    for suffix, unit in (("_rad_s", "rad/s"), ("_rad", "rad"), ("_nm", "N*m"), ("_s", "s"), ("_pct", "%"),
                         ("_hz", "Hz"), ("_db", "dB")):
        if name.endswith(suffix):
            return unit
    return ""


def result_lines(view: StatusView) -> list[str]:
    """The result in lines, or [] while a run goes on (or none was started here)."""
    result = view.result
    if not view.connected or view.preset is None or not view.run_ended or result is None:
        return []
    if result.get("computing"):
        return [f"{view.preset} ended: computing its result..."]
    if result.get("error"):
        return [f"{view.preset} ended: {result['error']}"]
    trips = result.get("trips") or []
    if result.get("tripped"):
        why = trips[0].get("text") if trips and isinstance(trips[0], dict) else result.get("fault") or "a trip"
        why = view.trip_reason if view.trips else why  # the latch's words, with units
        lines = [f"TRIPPED {view.preset} after {_fmt(result.get('duration_s'), 's')}: {why}"]
    else:
        lines = [f"FINISHED {view.preset}: {_fmt(result.get('duration_s'), 's')}, {result.get('cycles', 0)} cycles"]
    overrides = result.get("overrides")
    shown = {path: value for path, value in overrides.items() if path != "duration_s"} \
        if isinstance(overrides, dict) else {}  # the duration is on the state line
    if shown:  # which of two runs of one lab this was (prefilter=null: lab 5's baseline)
        lines.append("  set " + ", ".join(f"{path}={_as_typed(value)}" for path, value in shown.items()))
    for axis, m in (result.get("metrics") or {}).items():
        if isinstance(m, dict):
            lines.append(f"  {axis:<5} rise {_fmt(m.get('rise_time_s'), 's')}  overshoot "
                         f"{_fmt(m.get('overshoot_pct'), '%')}  settling {_fmt(m.get('settling_time_s'), 's')}  "
                         f"rms error {_fmt(m.get('rms_error'))}")
    for name, value in (result.get("lesson") or {}).items():
        lines.append(f"  lesson {name}: {_lesson_value(value)} {_unit_of(name)}".rstrip())
    lines += identification_lines(view)
    recording = result.get("recording")
    lines.append(f"  recording {recording}  (open it: rerun {recording})" if recording else
                 "  not recorded (this console runs with --no-save)")
    return lines


IDENT_SHOWN = ("w_n_rad_s", "w_z_rad_s", "xi_n", "xi_z")
"""Model (7)'s parameters the result names: the resonance and anti-resonance the labs use."""


def identification_lines(view: StatusView) -> list[str]:
    """What an identification run found and where it was written (the runtime analyses
    the run after its end: status run.identification, runtime/ident/report.py)."""
    section = view.identification
    if section is None:
        return ["  identifying: FRF and model fits, written next to the recording..."] if view.identifying else []
    if "error" in section:
        return [f"  identification FAILED: {section['error']}"]
    lines = []
    model = section.get("model_7")
    if isinstance(model, dict):
        found = [f"{name} {_fmt(model[name].get('value'))}" for name in IDENT_SHOWN if isinstance(model.get(name), dict)]
        lines.append("  model (7): " + ", ".join(found))
    for key, what in (("model_file", "model file"), ("figure", "figure")):
        if section.get(key):
            lines.append(f"  {what} {section[key]}")
    return lines
