"""The Tune screen's preview: what the model predicts for a proposed value beside the
current one, before the value is applied (issue 14).

The console may import only runtime.ipc, runtime.config and runtime.errors, and the
analysis (python-control, seconds on a small machine) must not run on its UI thread, so
the console asks the runtime: `analyze {path, value}` on the command socket, answered by
`preview` in one of the server's daemon threads (runtime/daemon.py, OutsideWork), never on
the path of the E-stop.

The current loop is the running preset with every tunable at the value the loop has now
(the status's `tunable` values, which follow applied edits); the proposed one is that loop
with `path` set to `value`. Both are analysed on the rig's model (runtime.design.analysis).
"""

from __future__ import annotations

import math
import threading
from dataclasses import replace
from typing import Any

from pydantic import ValidationError

from runtime.config.load import Experiment, apply_assignment, get_path
from runtime.config.schema import Preset
from runtime.design.analysis import LoopAnalysis, analyze
from runtime.errors import CommandRefused

PREVIEW_POINTS = 500
"""Frequency points of the preview's loop gain: the margins are refined between them."""


def with_values(experiment: Experiment, values: dict[str, float]) -> Experiment:
    """The experiment with the preset's fields at `values` (dotted paths).

    Raises:
        CommandRefused: a value the preset's schema refuses (the message names the field).
    """
    data = experiment.preset.model_dump()
    for path, value in values.items():
        apply_assignment(data, path, value)
    try:
        preset = Preset.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        field = ".".join(str(p) for p in first["loc"])
        raise CommandRefused(f"analyze: {field}: {first['msg']}") from None
    return replace(experiment, preset=preset)


def figures(analysis: LoopAnalysis) -> dict[str, Any]:
    """The preview's numbers of one loop: stability, margins, Ms, the flexible mode."""
    flexible = analysis.flexible_mode
    return {"covered": analysis.covered, "note": analysis.note, "stable": analysis.stable,
            "gain_margin_db": analysis.gain_margin_db, "phase_crossover_rad_s": analysis.phase_crossover_rad_s,
            "phase_margin_deg": analysis.phase_margin_deg, "gain_crossover_rad_s": analysis.gain_crossover_rad_s,
            "sensitivity_peak": analysis.sensitivity_peak,
            "flexible_mode": None if flexible is None else {"frequency_rad_s": flexible[0], "damping": flexible[1]},
            "learning": None if analysis.learning is None else  # RC, ILC: the convergence condition
            {k: getattr(analysis.learning, k) for k in ("law", "value", "at_rad_s", "verdict", "converges")}}


_CURRENT_LOCK = threading.Lock()
_CURRENT: list[tuple[Experiment, tuple[tuple[str, float], ...], LoopAnalysis]] = []  # the loop now, latest last


def _current(experiment: Experiment, values: dict[str, float]) -> LoopAnalysis:
    """The analysis of the loop as it runs, computed once per run and set of values (every
    preview of a Tune edit compares with it); the run is held, not its id, which a later
    run's experiment could reuse."""
    key = tuple(sorted(values.items()))
    with _CURRENT_LOCK:  # one computation of it, whether a preview or the warm-up asks first
        for known, known_key, analysis in _CURRENT:
            if known is experiment and known_key == key:
                return analysis
        analysis = analyze(with_values(experiment, values), points=PREVIEW_POINTS)
        _CURRENT[:] = [*_CURRENT[-7:], (experiment, key, analysis)]
        return analysis


def warm_up(experiment: Experiment) -> None:
    """Analyse the loop at its starting values when a run with tunables starts, so that the
    first preview computes only the proposed loop (and python-control is imported by then:
    seconds on a loaded machine)."""
    tunable = experiment.preset.tunable
    if tunable and not analyze_not_covered(experiment):
        _current(experiment, {p: float(get_path(experiment.preset, p)) for p in tunable})


def analyze_not_covered(experiment: Experiment) -> bool:
    from runtime.design.analysis_result import not_covered_reason

    return not_covered_reason(experiment) is not None


def preview(experiment: Experiment, current_values: dict[str, float], path: str, value: float) -> dict[str, Any]:
    """The analysis of the running loop now and with `path` = `value`.

    Returns `{path, value, current, proposed, unstable}`: `unstable` is True when the model
    covers the loop and predicts the proposed value unstable.

    Raises:
        CommandRefused: `path` is not tunable in this preset, or `value` is not a finite number.
    """
    tunable = experiment.preset.tunable
    if path not in tunable:
        allowed = ", ".join(sorted(tunable)) or "none"
        raise CommandRefused(f"analyze: {path} is not tunable in {experiment.preset.name} (tunable: {allowed})")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise CommandRefused(f"analyze: {path}: the value must be a finite number, got {value!r}")
    values = {p: float(v) for p, v in current_values.items() if p in tunable}
    now = _current(experiment, values)
    proposed = analyze(with_values(experiment, {**values, path: float(value)}), points=PREVIEW_POINTS)
    return {"path": path, "value": float(value), "current": figures(now), "proposed": figures(proposed),
            "unstable": bool(proposed.covered and not proposed.stable)}
