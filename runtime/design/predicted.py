"""Predicted signals: the loop model's linear response to a run's own inputs, so that every
lesson number measured from the recording can be computed again, by the same metric over
the same window, on what the model says the bench should have done (issue 14).

The inputs are the run's: the reference as the chain generates it (runtime.blocks: the
preset's reference, its shaper designed as at start, its prefilter, or the motor references
and torque of the model-inverse feedforward), sampled at t = k dt as the loop samples it, so
that the predicted `reference.*` equals the recorded one; and the preset's disturbance (the
second motor's `load_torque` schedule), which enters the plant's load input through the same
current loop and delay. The loop is runtime.design.loopmodel's (the simulator's exact
discretisation, the controller's blocks as the transfer functions they realise), closed
here with both torque inputs and simulated with python-control's `forced_response` at the
run's period, from rest.

The plant is the model the preset's designs were made on (`shaper.model` or
`feedforward.model`, a model file) when one is named, else the rig's: a shaper designed on a
wrong model then predicts the small residual vibration its designer expected, and the run
shows what the bench does.

What the prediction leaves out, because the linear model does not hold it: Coulomb friction
and stiction, torque ripple, cogging and imbalance, encoder quantisation, measurement noise,
the higher bending modes, the torque limit (the clamp and the integrator's anti-windup),
live gain changes (the preset's gains are predicted) and the safe stop after a trip (the
prediction goes on as if none happened; the lesson windows end before the duration's). Where these matter, measured and predicted differ:
that difference is the lesson. The DOB and the two-motor controller are predicted by their
own models (runtime.design.analysis_dob, analysis_mimo; an unstable loop there gets no
prediction, and the reason says so); repetitive control and ILC are
runtime.design.predicted_learning's; state feedback and the robust controller
runtime.design.analysis_statespace's (their own closed loop, the same inputs and channels).
A combination a kind's model does not hold gets no prediction, and the reason says so.

`predict_loop` is the velocity PI(D)'s and the cascade's; runtime.design.analysis.predict_signals
picks the kind's model for any preset. The rest here (the run's inputs, the reference command,
the two-input plant, the channels) is what every kind's prediction shares.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np

from runtime.blocks.filters import lowpass1_alpha
from runtime.blocks.shapers import ShapedReference
from runtime.config.load import Experiment
from runtime.config.schema import PlantParams
from runtime.design import loopmodel
from runtime.design.discretisation import discretise
from runtime.design.feedforward import default_lead_s, model_inverse_feedforward
from runtime.design.models import design_plant
from runtime.design.preset_blocks import make_course_filter, make_reference
from runtime.design.shapers import shaper_impulses


@dataclass(frozen=True)
class Prediction:
    """The predicted signals (channel -> array, on the run's time base) and the plant they
    were predicted on; `signals` None and `why_not` the reason when nothing is predicted."""

    signals: dict[str, np.ndarray] = field(default_factory=dict)
    model: str = ""
    why_not: str | None = None


@dataclass(frozen=True)
class _Inputs:
    """The loop's inputs per cycle: reference value, rate and accel as the controller takes
    them, the recorded reference, the feedforward torque and the second motor's torque."""

    value: np.ndarray
    rate: np.ndarray
    accel: np.ndarray
    recorded_position: np.ndarray
    feedforward_nm: np.ndarray
    load_nm: np.ndarray


def prediction_plant(experiment: Experiment, given: PlantParams | None = None) -> tuple[PlantParams, str]:
    """(plant, its name): `given` when a caller gives one, else the model file a design of
    the preset names (the robust or state-feedback controller's, the shaper's, the
    feedforward's: the prediction is then what its designer expected), else the rig's plant."""
    if given is not None:
        return given, "the given model"
    preset = experiment.preset
    for section in (preset.robust, preset.state_feedback, preset.shaper, preset.feedforward):
        if section is not None and section.model is not None:
            return design_plant(section.model, experiment.rig, experiment.preset_path), f"model file {section.model}"
    return experiment.rig.plant, f"the plant of rig {experiment.rig.name}"


def predict_loop(experiment: Experiment, cycles: int, origin_rad: tuple[float, float] = (0.0, 0.0),
                 plant: PlantParams | None = None) -> Prediction:
    """The predicted signals of `cycles` cycles of a run of the velocity PI(D) or the
    cascade with their filters (runtime.design.analysis.predict_signals: every kind),
    positions from `origin_rad` (motor, load: where the bench stood at the start)."""
    plant, model = prediction_plant(experiment, plant)
    dt = experiment.rig.period_s
    t = np.arange(cycles) * dt
    spec = loopmodel.loop_spec(experiment.preset, dt)
    inputs = run_inputs(experiment, t)
    command = reference_command(experiment, spec, inputs, t)
    y, torque = _closed_loop_response(plant, spec, dt, t, command, inputs.load_nm)
    return Prediction(signal_channels(experiment, spec, t, y, torque, inputs, origin_rad), model)


def run_inputs(experiment: Experiment, t: np.ndarray) -> _Inputs:
    """The inputs the chain generates at each t (runtime.experiment / runtime.stages: shaper,
    then the feedforward's motor references or the prefilter)."""
    preset, rig = experiment.preset, experiment.rig
    reference = make_reference(preset.reference)
    if preset.shaper is not None:
        reference = ShapedReference(reference, shaper_impulses(experiment))
    rows = np.array([reference.at(float(tk)) for tk in t]).reshape(-1, 3)
    value, rate, accel = rows[:, 0].copy(), rows[:, 1].copy(), rows[:, 2].copy()
    recorded = value.copy()
    feedforward = np.zeros(len(t))
    if preset.feedforward is not None:
        ff_plant = design_plant(preset.feedforward.model, rig, experiment.preset_path)
        lead = preset.feedforward.lead_s if preset.feedforward.lead_s is not None else default_lead_s(ff_plant, rig.period_s)
        block = model_inverse_feedforward(ff_plant, lead)
        for k, tk in enumerate(t):
            feedforward[k] = block.update(reference, float(tk))
            value[k], rate[k] = block.motor_position_ref_rad, block.motor_velocity_ref_rad_s
        accel[:] = 0.0  # its torque replaces J * accel (CourseStages.reference_at)
    elif preset.prefilter is not None:  # each derivative through its own copy of the filter
        for column in (value, rate, accel):
            _filter_in_place(make_course_filter(preset.prefilter, rig.period_s), column)
        recorded = value.copy()
    disturbance = make_reference(preset.load_torque) if preset.load_torque is not None else None
    load = np.array([disturbance.at(float(tk))[0] for tk in t]) if disturbance is not None else np.zeros(len(t))
    return _Inputs(value, rate, accel, recorded, feedforward, load)


def _filter_in_place(block: object, x: np.ndarray) -> None:
    block.reset(0.0)
    for k in range(len(x)):
        x[k] = block.update(float(x[k]))


def reference_command(experiment: Experiment, spec: loopmodel.LoopSpec, inputs: _Inputs,
                       t: np.ndarray) -> np.ndarray:
    """The torque the references add to the motor command [N*m]: through the velocity PI
    and the torque and control-action filters, as runtime.blocks.cascade and the stages do."""
    dt = experiment.rig.period_s
    z = control.tf([1.0, 0.0], [1.0], dt)
    pi = spec.kp + spec.ki * dt * z / (z - 1.0)
    series = loopmodel.filter_tf(spec.torque_filter, dt) * loopmodel.filter_tf(spec.control_filter, dt)
    command = inputs.feedforward_nm.copy()  # added after the control-action filter
    if experiment.preset.kind == "position":
        position = experiment.preset.controller.position
        plant = experiment.rig.plant  # the chain's J: the rig's inertias
        inertia = plant.motor_inertia_kg_m2 + plant.total_load_inertia_kg_m2
        paths = ((series * pi, spec.position_kp, inputs.value), (series * pi, position.velocity_feedforward, inputs.rate),
                 (series, position.accel_feedforward * inertia, inputs.accel))
    else:
        paths = ((series * pi, 1.0, inputs.value),)
    for system, gain, u in paths:
        if gain != 0.0:
            command += _response(system * gain, t, u)
    return command


def _response(system: control.TransferFunction, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The response of a SISO system, from rest, to u sampled at t."""
    if not np.any(u):
        return np.zeros(len(t))
    sys = control.ss(control.minreal(system, verbose=False))
    return np.asarray(control.forced_response(sys, T=t, U=u, squeeze=False).outputs)[0]


def plant2_ss(plant: PlantParams, dt_s: float) -> control.StateSpace:
    """(motor, load) torque commands -> (pm, wm, pl, wl), exact at the samples: the two-input
    form of loopmodel.plant_ss (each command's previous value held for the delay's fraction)."""
    model = discretise(plant, dt_s)
    n = len(model.states)
    a = np.zeros((n + 2, n + 2))
    a[:n, :n] = model.phi
    a[:n, n:] = model.gamma_old
    b = np.zeros((n + 2, 2))
    b[:n, :] = model.gamma_new
    b[n:, :] = np.eye(2)
    c = np.zeros((4, n + 2))
    for row, name in enumerate(loopmodel.OUTPUTS):
        c[row, model.states.index(name)] = 1.0
    sys = control.ss(a, b, c, np.zeros((4, 2)), dt_s)
    delay = control.ss(np.zeros((2, 2)), np.eye(2), np.eye(2), np.zeros((2, 2)), dt_s)
    for _ in range(model.whole_delay_periods):
        sys = control.series(delay, sys)
    return sys


def _closed_loop_response(plant: PlantParams, spec: loopmodel.LoopSpec, dt: float, t: np.ndarray,
                          command: np.ndarray, load_nm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((pm, wm, pl, wl) over t, the motor torque command) with the feedback closed."""
    k = loopmodel.controller_ss(spec, dt)  # (pm, wm, pl, wl) -> motor torque, the feedback part
    k2 = control.ss(k.A, k.B, np.vstack([k.C, np.zeros_like(k.C)]), np.vstack([k.D, np.zeros_like(k.D)]), dt)
    closed = control.feedback(plant2_ss(plant, dt), k2, sign=+1)
    y = np.asarray(control.forced_response(closed, T=t, U=np.vstack([command, load_nm]), squeeze=False).outputs)
    feedback = np.asarray(control.forced_response(k, T=t, U=y, squeeze=False).outputs)[0]
    return y, command + feedback


def signal_channels(experiment: Experiment, spec: loopmodel.LoopSpec, t: np.ndarray, y: np.ndarray, torque: np.ndarray,
              inputs: _Inputs, origin_rad: tuple[float, float]) -> dict[str, np.ndarray]:
    """The recorded channels the lessons read, from the predicted outputs."""
    pm, wm, pl, wl = y
    dt = experiment.rig.period_s
    fed_back = _fed_back_velocity(spec, dt, t, y)
    out = {"time_s": t, "motor.position_rad": origin_rad[0] + pm, "motor.velocity_rad_s": wm,
           "load.position_rad": origin_rad[1] + pl, "load.velocity_rad_s": wl, "shaft.twist_rad": pm - pl,
           "motor.torque_cmd_nm": torque, "controller.torque_nm": torque,
           "load.torque_cmd_nm": inputs.load_nm, "disturbance.torque_nm": inputs.load_nm,
           "controller.velocity_est_rad_s": fed_back}
    if experiment.preset.kind == "position":
        position = experiment.preset.controller.position
        velocity_ref = spec.position_kp * (inputs.value - pm) + position.velocity_feedforward * inputs.rate
        out.update({"reference.position_rad": origin_rad[0] + inputs.recorded_position,
                    "reference.velocity_rad_s": inputs.rate, "error.position_rad": inputs.value - pm})
    else:
        velocity_ref = inputs.value
        out["reference.velocity_rad_s"] = inputs.value
    out["controller.velocity_ref_rad_s"] = velocity_ref
    out["error.velocity_rad_s"] = velocity_ref - fed_back
    return out


def _fed_back_velocity(spec: loopmodel.LoopSpec, dt: float, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The velocity the loop feeds back (before the PID's own feedback filter): the drive's
    or the encoder difference's of the fed-back side, through the measurement filter."""
    position, velocity = (y[0], y[1]) if spec.feedback_side == "motor" else (y[2], y[3])
    measurement = loopmodel.filter_tf(spec.measurement_filter, dt)
    if spec.encoder_cutoff_hz is None:
        return _response(measurement, t, velocity)
    z = control.tf([1.0, 0.0], [1.0], dt)
    a = lowpass1_alpha(spec.encoder_cutoff_hz, dt)
    return _response(measurement * (a * (z - 1.0) / (dt * (z - (1.0 - a)))), t, position)
