"""A run's summary: trips in words, step metrics per axis, the lesson's numbers measured
beside predicted, loop timing and the recording. Headless runs write it (`--summary`),
the console's Run screen shows it (status `run.result`, computed by `Runtime`)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from runtime.config.load import Experiment
from runtime.course.figures import lesson_figures
from runtime.course.lessons import lesson_metrics
from runtime.metrics import experiment_metrics, timing_stats
from runtime.safety.supervisor import describe_trip


class FinishedRun(Protocol):
    """What a summary reads of a run (runtime.run_record.RunRecord)."""

    info: dict[str, Any]
    save_path: Path | None

    def signals(self) -> dict[str, np.ndarray]: ...


def build_summary(experiment: Experiment, run: FinishedRun, realtime: dict[str, Any]) -> dict[str, Any]:
    """The run's account: trips, step metrics per axis, loop timing."""
    signals = run.signals()
    info = run.info
    preset = experiment.preset
    cycles = len(signals["cycle"])
    metrics = experiment_metrics(preset.kind, signals, preset.metrics, preset.duration_s) if cycles else {}
    timing = timing_stats(signals["timing.lateness_us"], signals["timing.compute_us"]) if cycles else {}
    timing.update({"overruns": int(info.get("overruns", 0)), "realtime_mode": realtime.get("mode"),
                   "realtime": realtime})
    lesson = lesson_metrics(experiment, signals) if cycles and preset.lesson else {}
    figures = lesson_figures(experiment, lesson, signals) if lesson else {}
    trips = [{"interlock": t["interlock"], "time_s": t["time_s"], "value": t["value"],
              "threshold": t["threshold"], "cycle": t["cycle"], "text": describe_trip(t)}
             for t in info.get("trips", [])]
    return {"preset": preset.name, "rig": experiment.rig.name, "kind": preset.kind,
            "cycles": cycles, "duration_s": cycles * experiment.rig.period_s,
            "tripped": bool(info.get("tripped", False)), "trips": trips,
            "fault": info.get("fault"), "end": info.get("end"), "metrics": metrics, "lesson": lesson,
            "lesson_figures": figures, "timing": timing,
            "dropped_rows": int(info.get("dropped", 0)),
            "recording": str(run.save_path) if run.save_path else None,
            "overrides": {k: v for k, v in experiment.overrides}, "finished_at": time.time()}


_SIDE_KEYS = ("cycles", "duration_s", "tripped", "trips", "fault", "end", "metrics", "lesson", "lesson_figures",
              "recording", "overrides")


def add_sides(summary: dict[str, Any], experiment: Experiment, sides: list[tuple[Any, dict[str, Any] | None, str | None]]) -> None:
    """The baseline's and the variants' accounts beside the main run's (runtime.paired):
    `baseline` and `variants` entries, each with its own trips and lesson; every lesson
    figure gains `baseline`, the same figure on the baseline run (None when it did not run)."""
    from runtime.course.figures import add_baseline

    for side, side_summary, why in sides:
        entry: dict[str, Any] = {"name": side.name, "set": dict(side.assignments), "ran": side_summary is not None,
                                 "why": why}
        if side_summary is not None:
            entry.update({key: side_summary[key] for key in _SIDE_KEYS})
        if side.role == "baseline":
            summary["baseline"] = entry
            add_baseline(summary["lesson_figures"], entry.get("lesson_figures"))
        else:
            summary.setdefault("variants", []).append(entry)
    if summary.get("variants"):
        from runtime.course.variants import variant_study

        plants = {side.name: side.experiment.rig.plant for side, _, _ in sides if side.role == "variant"}
        summary["variant_study"] = variant_study(experiment, summary, plants)


def study_lines(summary: dict[str, Any]) -> list[str]:
    """The variants' study for the terminal (runtime.course.variants), none without variants."""
    if not summary.get("variant_study"):
        return []
    from runtime.course.variants import format_study

    return format_study(summary["variant_study"])
