"""A preset's sections as blocks: the one place that reads the schema's specs and hands the
blocks of runtime/blocks/ their plain numbers (cutoffs, gains, limits, profile parameters).

The blocks themselves never see a pydantic spec, so they stay the per-cycle floor that
imports nothing of the configuration; the chain (runtime.experiment, runtime.stages)
builds them through these functions.
"""

from __future__ import annotations

from runtime.blocks.biquad import Biquad
from runtime.design.filters import biquad, notch
from runtime.blocks.cascade import CascadeController, VelocityLoop
from runtime.blocks.estimators import EncoderVelocity
from runtime.blocks.filters import LowPass1, LowPass2, Passthrough
from runtime.blocks.pid import Pid
from runtime.blocks.profiles import PolynomialMove
from runtime.blocks.references import Ramp, Reference, SCurve, Sequence, Step, Trapezoid
from runtime.config import schema


def make_filter(spec: schema.LowPass1 | schema.LowPass2 | None, dt_s: float) -> LowPass1 | LowPass2 | Passthrough:
    """The filter a preset describes; Passthrough when it names none."""
    if spec is None:
        return Passthrough()
    if isinstance(spec, schema.LowPass1):
        return LowPass1(spec.cutoff_hz, dt_s)
    if isinstance(spec, schema.LowPass2):
        return LowPass2(spec.cutoff_hz, spec.damping, dt_s)
    raise TypeError(f"not a filter spec: {type(spec).__name__}")


def make_course_filter(spec: object, dt_s: float) -> Biquad | LowPass1 | LowPass2 | Passthrough | None:
    """A course filter (low-pass, notch or biquad of eq. (8)); None for none."""
    if spec is None:
        return None
    if isinstance(spec, schema.NotchFilter):
        return notch(spec.frequency_hz, spec.depth_damping, spec.width_damping, dt_s)
    if isinstance(spec, schema.BiquadFilter):
        return biquad(spec.zero_frequency_hz, spec.zero_damping, spec.pole_frequency_hz, spec.pole_damping, dt_s)
    return make_filter(spec, dt_s)


def make_velocity_estimator(
    spec: schema.EncoderVelocity | schema.DriveVelocity, dt_s: float
) -> EncoderVelocity | None:
    """The estimator a preset's velocity_source asks for; None for the drive's own velocity."""
    if isinstance(spec, schema.EncoderVelocity):
        return EncoderVelocity(spec.cutoff_hz, dt_s)
    if isinstance(spec, schema.DriveVelocity):
        return None
    raise TypeError(f"not a velocity source spec: {type(spec).__name__}")


def make_reference(
    spec: schema.StepRef
    | schema.RampRef
    | schema.TrapezoidRef
    | schema.SCurveRef
    | schema.SequenceRef,
) -> Reference:
    """The reference a preset describes."""
    if isinstance(spec, schema.StepRef):
        return Step(spec.value, spec.at_s)
    if isinstance(spec, schema.RampRef):
        return Ramp(spec.slope_per_s, spec.duration_s, spec.at_s)
    if isinstance(spec, schema.TrapezoidRef):
        return Trapezoid(spec.distance, spec.max_rate, spec.max_accel, spec.at_s)
    if isinstance(spec, schema.SCurveRef):
        return SCurve(spec.distance, spec.max_rate, spec.max_accel, spec.max_jerk, spec.at_s)
    if isinstance(spec, schema.SequenceRef):
        return Sequence([make_reference(item) for item in spec.items])
    if isinstance(spec, schema.PolynomialRef):  # the course's snap-smooth move
        return PolynomialMove(spec.distance, spec.duration_s, spec.at_s)
    raise TypeError(f"not a reference spec: {type(spec).__name__}")


def pid_from_params(params: schema.PidParams, dt_s: float, default_limit: float) -> Pid:
    """From a preset's PidParams; output_limit_nm when given, else `default_limit`."""
    limit = params.output_limit_nm if params.output_limit_nm is not None else default_limit
    return Pid(params.kp, params.ki, params.kd, dt_s, params.derivative_filter_s, limit)


def _limit(params: schema.PidParams, torque_limit_nm: float) -> float:
    """The preset's output limit, never above the applied torque limit: anti-windup only
    works if the Pid clamps no later than the drive does."""
    wanted = params.output_limit_nm if params.output_limit_nm is not None else torque_limit_nm
    return min(wanted, torque_limit_nm)


def _velocity_loop(
    params: schema.PidParams,
    feedback: schema.Filter | None,
    torque: schema.Filter | None,
    dt_s: float,
    torque_limit_nm: float,
) -> VelocityLoop:
    pid = pid_from_params(params, dt_s, torque_limit_nm)
    pid.output_limit = _limit(params, torque_limit_nm)
    return VelocityLoop(pid, make_filter(feedback, dt_s), make_filter(torque, dt_s))


def build_velocity_loop(
    spec: schema.VelocityPid, dt_s: float, torque_limit_nm: float
) -> VelocityLoop:
    """The velocity loop a preset describes (the velocity source is built separately,
    see make_velocity_estimator)."""
    return _velocity_loop(
        spec.velocity, spec.feedback_filter, spec.torque_filter, dt_s, torque_limit_nm
    )


def build_cascade(
    spec: schema.Cascade, dt_s: float, torque_limit_nm: float, inertia_kg_m2: float
) -> CascadeController:
    """The cascade a preset describes; inertia_kg_m2 is the J of the accel feedforward
    (motor plus load side for the rigid-body motion)."""
    loop = _velocity_loop(
        spec.velocity, spec.feedback_filter, spec.torque_filter, dt_s, torque_limit_nm
    )
    position = spec.position
    return CascadeController(
        position.kp, loop, position.velocity_feedforward, position.accel_feedforward, inertia_kg_m2
    )
