"""Load-time checks of the course sections: a bad combination never starts."""

from __future__ import annotations

from pathlib import Path

from runtime.blocks.profiles import check_smooth_enough
from runtime.channels import INDEX
from runtime.config.sampling_rules import dob_delay_problems, filter_problems
from runtime.config.schema import Preset, Rig
from runtime.design.models import design_plant, load_plant_params
from runtime.design.preset_blocks import make_course_filter, make_reference
from runtime.errors import ConfigError

def check_course(preset: Preset, rig: Rig, path: Path) -> list[str]:
    """One line per problem, naming the file and the field."""
    source = str(path)
    problems = _lesson_problems(preset, source)
    if preset.feedforward is not None:
        if preset.kind != "position":
            problems.append(f"{source}: feedforward: eq. (9) needs kind 'position' (the reference is the load's motion)")
        why = check_smooth_enough(make_reference(preset.reference), 4, "feedforward model_inverse")
        if why:
            problems.append(f"{source}: reference: {why}")
        if preset.prefilter is not None:
            problems.append(f"{source}: prefilter: not with a feedforward (filter the profile instead)")
    if preset.state_feedback is not None and preset.kind != "velocity":
        problems.append(f"{source}: state_feedback: needs kind 'velocity' (it regulates the motor velocity)")
    if preset.state_feedback is not None:
        problems += [f"{source}: tunable.{path}: state_feedback replaces the velocity PID; its gains cannot be tuned"
                     for path in preset.tunable if path.startswith("controller.velocity.")]
    if preset.state_feedback is not None and preset.state_feedback.type == "poles":
        count = sum(2 if p.damping < 1.0 else 1 for p in preset.state_feedback.poles)
        if count != 6:
            problems.append(f"{source}: state_feedback.poles: {count} poles given (pairs count two); the regulator has 6")
    if preset.ilc is not None:
        problems += _ilc_problems(preset, source)
        samples = int(round(preset.ilc.trial_s / rig.period_s))
        if preset.ilc.type == "basis" and preset.ilc.basis_count > samples:
            problems.append(f"{source}: ilc.basis_count: {preset.ilc.basis_count} basis functions for a trial of "
                            f"{samples} samples; at most one per sample")
    if preset.mimo is not None and (preset.kind != "velocity" or preset.state_feedback is not None):
        problems.append(f"{source}: mimo: needs kind 'velocity' and no state_feedback (it replaces the velocity PID)")
    if preset.robust is not None and (preset.kind != "velocity" or preset.state_feedback is not None
                                      or preset.mimo is not None):
        problems.append(f"{source}: robust: needs kind 'velocity' and no state_feedback or mimo (it replaces the velocity PID)")
    if preset.robust is not None:
        problems += [f"{source}: tunable.{path}: robust replaces the velocity PID; its gains cannot be tuned"
                     for path in preset.tunable if path.startswith("controller.velocity.")]
    if preset.disturbance_observer is not None:
        problems += _dob_problems(preset, rig, path)
    if preset.repetitive is not None and preset.kind != "velocity":
        problems.append(f"{source}: repetitive: needs kind 'velocity' (it acts on the velocity error)")
    for section in ("shaper", "feedforward", "disturbance_observer", "state_feedback", "ilc", "robust"):
        spec = getattr(preset, section)
        if spec is not None and spec.model is not None:
            problems += _model_problems(spec.model, path, f"{section}.model")
    for section in ("prefilter", "measurement_filter", "control_filter"):
        spec = getattr(preset, section)
        if not filter_problems(spec, section, rig, source):  # those are refused in runtime.config.sampling_rules
            problems += _filter_problems(spec, rig.period_s, f"{source}: {section}")
    if preset.shaper is not None and (preset.shaper.frequency_hz is None) != (preset.shaper.damping is None):
        problems.append(f"{source}: shaper: give frequency_hz and damping together, or neither (closed-loop mode)")
    return problems


def _lesson_problems(preset: Preset, source: str) -> list[str]:
    problems = []
    names = set()
    for n, metric in enumerate(preset.lesson):
        where = f"{source}: lesson.{n}"
        if metric.name in names:
            problems.append(f"{where}.name: {metric.name!r} is used twice")
        names.add(metric.name)
        for field in ("signal", "minus"):  # the schema says which kinds have them
            name = getattr(metric, field, None)
            if name is not None and name not in INDEX:
                problems.append(f"{where}.{field}: unknown channel {name!r} (see runtime/channels.py)")
        if metric.type == "periodic_rms" and metric.period_s is None:
            problems.append(f"{where}.period_s: a periodic_rms metric needs the period to average over")
        if getattr(metric, "to_s", None) is not None and metric.to_s <= metric.from_s:
            problems.append(f"{where}.to_s: must be after from_s ({metric.from_s})")
    return problems


def _model_problems(model: str, path: Path, field: str) -> list[str]:
    try:
        load_plant_params(model, path)
    except ConfigError as exc:
        return [f"{path}: {field}: {line}" for line in exc.problems]
    return []


def _dob_problems(preset: Preset, rig: Rig, path: Path) -> list[str]:
    spec = preset.disturbance_observer
    try:
        plant = design_plant(spec.model, rig, path)
    except ConfigError:
        return []  # named by _model_problems
    return dob_delay_problems(plant, spec.model, rig, str(path))


def _filter_problems(spec: object, dt_s: float, where: str) -> list[str]:
    try:
        make_course_filter(spec, dt_s)
    except ValueError as exc:
        return [f"{where}: {exc}"]
    return []


def _ilc_problems(preset: Preset, source: str) -> list[str]:
    spec = preset.ilc
    problems = []
    if preset.kind != "position":
        problems.append(f"{source}: ilc: needs kind 'position' (it learns from the position error)")
    needed = spec.trials * (spec.trial_s + spec.rest_s)
    if preset.duration_s < needed - 1e-9:
        problems.append(f"{source}: duration_s: {preset.duration_s} s is shorter than {spec.trials} trials of "
                        f"{spec.trial_s + spec.rest_s} s ({needed:g} s)")
    reference = make_reference(preset.reference)
    if reference.end_s > spec.trial_s or abs(reference.at(spec.trial_s)[0]) > 1e-9:
        problems.append(f"{source}: reference: an ILC trial's reference must end back at its start within "
                        f"ilc.trial_s ({spec.trial_s} s): every trial starts from the same state")
    return problems
