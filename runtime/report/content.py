"""What a lab report says about one recording, computed from the recording alone.

The recording carries the validated preset as run (`parameters.values`, with any `--set`
applied), the rig's YAML and the --set values; from them the experiment is rebuilt and
the summary's step metrics and lesson metrics are computed again from the recorded
signals, with the same functions a headless run uses (runtime.metrics, runtime.course.lessons).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from runtime.config.load import Experiment, parse_yaml, validate
from runtime.config.schema import Preset, Rig
from runtime.errors import MotionbenchError, RecordingError
from runtime.telemetry.dataframe import RunData

# lesson metrics computed from the linear model of the loop, not from the recorded signals
PREDICTED = frozenset({"largest_stable_gain", "best_damping", "closed_loop_damping", "closed_loop_frequency",
                       "state_feedback_damping", "resonance_ratio_table", "resonance_ratio_optimum",
                       "robust_norm", "robust_sensitivity_peak", "robust_min_damping"})
WARN_KINDS = ("trip", "fault")


@dataclass
class RunReport:
    """One recording's part of the report."""

    run: RunData
    label: str  # short name in legends and table headers
    experiment: Experiment | None
    overrides: dict[str, str]
    metrics: dict[str, dict[str, float | None]] = field(default_factory=dict)
    lesson: dict[str, Any] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)  # what could not be computed, and why

    @property
    def preset(self) -> Preset | None:
        return self.experiment.preset if self.experiment else None

    @property
    def trips(self) -> list[dict[str, Any]]:
        events = self.run.events
        return [{key: events[key][i] for key in events} for i, kind in enumerate(events["kind"]) if kind in WARN_KINDS]


def rebuild_experiment(run: RunData) -> Experiment:
    """The preset (as run) and the rig from the recording's properties.

    Raises:
        RecordingError: the recording does not carry them (not written by motionbench).
    """
    props = run.properties
    values = props.get("parameters", {}).get("values")
    rig_yaml = props.get("rig", {}).get("yaml")
    if not values or rig_yaml is None:
        raise RecordingError(f"{run.path}: carries no preset and rig properties (not a motionbench run?)")
    try:
        preset = Preset.model_validate_json(values)
        rig = validate(Rig, parse_yaml(rig_yaml, f"{run.path}: rig"), f"{run.path}: rig")
    except (ValueError, MotionbenchError) as exc:
        raise RecordingError(f"{run.path}: its preset or rig does not validate with this version: "
                             f"{str(exc).splitlines()[0]}") from None
    overrides = tuple(_overrides(run).items())
    preset_props, rig_props = props.get("preset", {}), props["rig"]
    return Experiment(preset, rig, Path(preset_props.get("file", "")), Path(rig_props.get("file", "")),
                      preset_props.get("yaml", ""), rig_yaml, overrides)


def _overrides(run: RunData) -> dict[str, str]:
    return {k: v for k, v in run.properties.get("parameters", {}).items() if k != "values"}


def analyse(run: RunData, label: str) -> RunReport:
    """The report's numbers for one run; what cannot be computed is said in `problems`."""
    try:
        experiment = rebuild_experiment(run)
    except RecordingError as exc:
        return RunReport(run, label, None, _overrides(run), problems=[str(exc)])
    report = RunReport(run, label, experiment, _overrides(run))
    signals = run.signals
    if len(signals["cycle"]) == 0:
        report.problems.append("the recording holds no samples")
        return report
    preset = experiment.preset
    from runtime.metrics import experiment_metrics

    report.metrics = experiment_metrics(preset.kind, signals, preset.metrics, preset.duration_s)
    if preset.lesson:
        from runtime.course.lessons import lesson_metrics

        try:
            report.lesson = lesson_metrics(experiment, signals)
        except (MotionbenchError, ValueError, KeyError, np.linalg.LinAlgError) as exc:
            report.problems.append(f"lesson metrics: {type(exc).__name__}: {exc}")
    return report


def labels(runs: list[RunData]) -> list[str]:
    """Legend names: the file stem, with the --set values when stems would not tell runs apart."""
    out = []
    for run in runs:
        extra = ", ".join(f"{k}={v}" for k, v in _overrides(run).items())
        out.append(run.path.stem + (f" ({extra})" if extra else ""))
    return out

