"""Headless runs: one preset through the same runtime, a progress bar, a summary."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any, TextIO

from runtime.backends.faults import parse_fault
from runtime.config.load import Experiment
from runtime.errors import CommandRefused, MotionbenchError
from runtime.paired import Side, side_save_path
from runtime.presets import load_preset, paired_sides
from runtime.safety.supervisor import describe_trip
from runtime.loop_host import Runtime
from runtime.run_record import RunRecord
from runtime.summary import add_sides, build_summary, study_lines


def run_headless(preset: str, *, rig: str | None = None, overrides: tuple[str, ...] = (),
                 save: Path | None = None, summary_path: Path | None = None,
                 as_fast_as_possible: bool = False, connect_url: str | None = None,
                 out: TextIO = sys.stderr, model_path: Path | None = None,
                 injections: tuple[str, ...] = (), baseline: bool = True) -> tuple[int, dict[str, Any]]:
    """Run one preset to its end, then its baseline and variants (runtime.paired) unless
    `baseline` is False; returns (exit code, summary).

    Exit code 0 on success, 2 when an interlock tripped (in any of the runs), 130 when interrupted.
    Raises:
        ConfigError: the preset, rig or overrides are not valid (nothing started).
        CommandRefused: an --inject, an output file or the viewer URL is refused (nothing started).
    """
    experiment = load_preset(preset, rig, overrides, sides=baseline)
    sides = paired_sides(experiment) if baseline else []
    faults = [parse_fault(text) for text in injections]  # refused before anything starts
    check_outputs(save=save, summary=summary_path, model=model_path, connect_url=connect_url)
    bench = _Bench(as_fast_as_possible, seed=experiment.preset.seed, single=not sides)
    interrupted, side_runs = False, []
    try:
        runtime = bench.on(experiment.rig)
        print(f"motionbench: {experiment.preset.name} on {experiment.rig.name}, "
              f"real-time: {runtime.realtime_report.get('mode')}", file=out)
        for fault in faults:  # scheduled for the main run at their at_s (default: at its start)
            runtime.inject(fault.kind, fault.axis, fault.value, 0.0 if fault.at_s is None else fault.at_s,
                           fault.duration_s)
        run = runtime.start_run(experiment, save, connect_url)
        for note in run.notes:  # e.g. the save path existed: a new name, never an overwrite
            print(f"motionbench: {note}", file=out)
        interrupted = _follow(runtime, run, out)
        previous = run
        for side in sides:
            # beside the main recording as it was written (a new name if --save existed)
            side_run, why, interrupted = _run_side(bench, side, previous, run.save_path, connect_url, interrupted, out)
            side_runs.append((side, side_run, why))
            previous = side_run or previous
    finally:
        bench.close()
    summary = build_summary(experiment, run, bench.realtime_report)
    if experiment.preset.kind == "identify":
        summary["identification"] = _identification(experiment, run, run.save_path, summary_path, model_path)
    add_sides(summary, experiment, [(s, None if r is None else build_summary(s.experiment, r, bench.realtime_report), w)
                                    for s, r, w in side_runs])
    if summary_path is not None:
        summary_path.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    print(format_summary(summary), file=out)
    if "identification" in summary:
        from runtime.ident.report import format_identification

        print(format_identification(summary["identification"]), file=out)
    failed = "error" in summary.get("identification", {})
    return (130 if interrupted else 2 if _any_tripped(summary) else 1 if failed else 0), summary


class _Bench:
    """The runtime the runs go through: one for the main run and every side on its rig;
    a side on another simulated bench (a flywheel variant) gets a runtime of its own."""

    def __init__(self, as_fast_as_possible: bool, seed: int | None, single: bool) -> None:
        self.afap, self.seed, self.single = as_fast_as_possible, seed, single
        self.runtime: Runtime | None = None
        self.realtime_report: dict[str, Any] = {}

    def on(self, rig: Any) -> Runtime:
        if self.runtime is not None and self.runtime.rig == rig:
            return self.runtime
        self.close()
        runtime = Runtime(rig, as_fast_as_possible=self.afap, exit_when_idle=self.single, seed=self.seed)
        runtime.result_on_end = False  # the summaries are computed here, once, after the runs
        self.runtime = runtime
        runtime.start()
        self.realtime_report = self.realtime_report or runtime.realtime_report
        return runtime

    def close(self) -> None:
        if self.runtime is not None:
            runtime, self.runtime = self.runtime, None
            runtime.close()


def _run_side(bench: _Bench, side: Side, previous: RunRecord, save: Path | None, connect_url: str | None,
              interrupted: bool, out: TextIO) -> tuple[RunRecord | None, str | None, bool]:
    """One side after the runs before it: (its record or None, why it did not run,
    interrupted). On the same bench it starts only once the previous run ended at rest; a
    trip stays latched (never reset here), so a side on the same bench is then refused."""
    label = f"{side.role} {side.name}"
    if interrupted:
        return None, "not run: interrupted", True
    same_bench = bench.runtime is not None and bench.runtime.rig == side.experiment.rig
    if same_bench and (previous.info.get("end") or {}).get("by") != "at rest":
        return None, f"not run: the bench was not shown at rest after {previous.experiment.preset.name}", False
    try:
        runtime = bench.on(side.experiment.rig)
        run = runtime.start_run(side.experiment, side_save_path(save, side), connect_url)
    except MotionbenchError as exc:
        return None, f"not run: {exc}", False
    print(f"motionbench: {label}: {_assignments(side.assignments)}", file=out)
    for note in run.notes:
        print(f"motionbench: {label}: {note}", file=out)
    return run, None, _follow(runtime, run, out)


def _assignments(pairs: Any) -> str:
    """`control_filter=null, kp=0.1`: a side's set as --set would spell it."""
    return ", ".join(f"{key}={'null' if value is None else value}" for key, value in pairs)


def _any_tripped(summary: dict[str, Any]) -> bool:
    sides = ([summary["baseline"]] if summary.get("baseline") else []) + summary.get("variants", [])
    return bool(summary["tripped"]) or any(side.get("tripped") for side in sides)


_VIEWER_SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")  # what rerun's connect_grpc takes


def check_outputs(*, save: Path | None, summary: Path | None, model: Path | None, connect_url: str | None) -> None:
    """Refuse, before the bench moves, an output the run could not write at its end.

    Raises:
        CommandRefused: a folder given as a file, a missing or read-only folder, a bad viewer URL.
    """
    for flag, path in (("--save", save), ("--summary", summary), ("--model", model)):
        if path is None:
            continue
        folder = path.parent if str(path.parent) else Path(".")
        if path.is_dir():
            raise CommandRefused(f"{flag} {path}: is a folder; give a file name, e.g. {path / 'run.rrd'}")
        if path.exists() and not path.is_file():
            raise CommandRefused(f"{flag} {path}: not a regular file; give a file name in a folder")
        if flag != "--save" and not folder.is_dir():  # the recording's folder is created; these are not
            raise CommandRefused(f"{flag} {path}: no such folder {folder}")
        existing = next((p for p in (folder, *folder.parents) if p.exists()), Path("/"))
        if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
            raise CommandRefused(f"{flag} {path}: cannot write in {existing}")
    if connect_url and not connect_url.startswith(_VIEWER_SCHEMES):
        raise CommandRefused(f"--connect {connect_url!r}: not a rerun viewer URL; allowed: one starting with "
                             f"{', '.join(_VIEWER_SCHEMES)} (or --connect alone for the default)")


def _identification(experiment: Experiment, run: RunRecord, save: Path | None, summary_path: Path | None,
                    model_path: Path | None) -> dict[str, Any]:
    """Estimation and fits from the recorded rows, here in the server process (never in the loop)."""
    from runtime.ident.report import ANALYSIS_ERRORS, run_identification

    try:
        return run_identification(experiment, run.signals(), save, summary_path, model_path)
    except ANALYSIS_ERRORS as exc:
        return {"error": f"{type(exc).__name__}: {exc}"}


def _follow(runtime: Runtime, run: RunRecord, out: TextIO) -> bool:
    """Show progress until the run ends; Ctrl-C asks for a safe stop, twice aborts."""
    interrupts = 0
    duration = run.experiment.preset.duration_s
    show = out.isatty()
    while not run.ended.is_set():
        try:
            if show:
                _progress(out, runtime.control["run_time_s"], duration)
            run.ended.wait(0.2)  # the runtime's pipe reader ends the run, dead loop or not
        except KeyboardInterrupt:
            interrupts += 1
            _interrupt(runtime, interrupts, out)
    if show:
        _progress(out, duration, duration)
        print(file=out)
    return interrupts > 0


def _interrupt(runtime: Runtime, count: int, out: TextIO) -> None:
    try:
        if count == 1:
            print("\ninterrupted: safe stop (Ctrl-C again to cut torque)", file=out)
            runtime.call("stop")
        else:
            runtime.call("abort")
    except MotionbenchError as exc:
        print(f"  ({exc})", file=out)


def _progress(out: TextIO, done_s: float, total_s: float) -> None:
    share = min(1.0, max(0.0, done_s / total_s)) if total_s else 1.0
    bar = "#" * int(share * 30)
    out.write(f"\r  [{bar:<30}] {done_s:6.2f} / {total_s:.2f} s")
    out.flush()


def format_summary(summary: dict[str, Any]) -> str:
    """A few lines for a person at the terminal."""
    lines = [f"{summary['preset']} on {summary['rig']}: {summary['cycles']} cycles, "
             f"{summary['duration_s']:.3f} s, " + ("TRIPPED" if summary["tripped"] else "ok")]
    for trip in summary["trips"]:
        lines.append(f"  trip {trip.get('text') or describe_trip(trip)}")  # a drive fault's code in words
    if summary.get("fault"):
        lines.append(f"  fault: {summary['fault']}")
    if summary.get("end"):
        lines.append(_end_line(summary["end"]))
    for axis, m in summary["metrics"].items():
        lines.append(f"  {axis:5s} rise {_fmt(m['rise_time_s'], 's')}  overshoot {_fmt(m['overshoot_pct'], '%')}"
                     f"  settling {_fmt(m['settling_time_s'], 's')}  rms error {m['rms_error']:.4g}")
    baseline = summary.get("baseline")
    for name, value in summary.get("lesson", {}).items():
        lines.append(f"  lesson {name}: {_fmt_lesson(value)}" + _baseline_of(baseline, name))
    t = summary["timing"]
    if "lateness_p99_us" in t:
        lines.append(f"  timing: lateness p50 {t['lateness_p50_us']:.1f} us, p99 {t['lateness_p99_us']:.1f} us, "
                     f"max {t['lateness_max_us']:.1f} us, overruns {t['overruns']}, "
                     f"compute p50 {t['compute_p50_us']:.1f} us; real-time: {t['realtime_mode']}")
    if summary["recording"]:
        lines.append(f"  recording: {summary['recording']} (open with: rerun {summary['recording']})")
    for role, side in ([("baseline", baseline)] if baseline else []) + [("variant", v) for v in summary.get("variants", [])]:
        lines += _side_lines(role, side)
    lines += study_lines(summary)
    return "\n".join(lines)


def _fmt_lesson(value: Any) -> str:
    if value is None:
        return "-"
    return ", ".join(_fmt_item(v) for v in value) if isinstance(value, list) else f"{value:.4g}"


def _baseline_of(baseline: dict[str, Any] | None, name: str) -> str:
    """`  (baseline no_notch: 0.0123)` after a lesson line, when the baseline ran."""
    if not baseline or not baseline.get("ran"):
        return ""
    value = baseline["lesson"].get(name)
    return "" if isinstance(value, list) else f"   (baseline {baseline['name']}: {_fmt_lesson(value)})"


def _side_lines(role: str, side: dict[str, Any]) -> list[str]:
    """A paired run's own account: how it ended, its trips, its recording; or why it did not run."""
    what = _assignments(side["set"].items())
    if not side["ran"]:
        return [f"  {role} {side['name']} ({what}): {side['why']}"]
    lines = [f"  {role} {side['name']} ({what}): {side['cycles']} cycles, {side['duration_s']:.3f} s, "
             + ("TRIPPED" if side["tripped"] else "ok")]
    lines += [f"    trip {trip.get('text') or describe_trip(trip)}" for trip in side["trips"]]
    if side.get("fault"):
        lines.append(f"    fault: {side['fault']}")
    if side["recording"]:
        lines.append(f"    recording: {side['recording']}")
    return lines


def _end_line(end: dict[str, Any]) -> str:
    """How the recording ended (runtime/safety/coast.py): at rest, or torque off at the
    coasting time limit without readings that show rest."""
    speeds = f"motor {end['motor_velocity_rad_s']:.2f} rad/s, load {end['load_velocity_rad_s']:.2f} rad/s"
    if end["by"] == "at rest":
        coasted = f" after coasting {end['coast_s']:.2f} s with torque off" if end["coast_s"] > 0 else ""
        return f"  end: at rest{coasted} ({speeds})"
    measured = "as measured" if end.get("readings_fresh", True) else "the last frame's: the bus is lost"
    return f"  end: torque off at the coasting limit of {end['coast_s']:.2f} s, rest not shown ({speeds}, {measured})"


def _fmt_item(value: Any) -> str:
    """One entry of a lesson list: a number, or a row of a table as k=v pairs."""
    if isinstance(value, dict):
        return "(" + " ".join(f"{k}={'-' if v is None else f'{v:.3g}'}" for k, v in value.items()) + ")"
    return f"{value:.3g}"


def _fmt(value: float | None, unit: str) -> str:
    return "-" if value is None else f"{value:.4g} {unit}"
