"""Predicted signals of the learning controllers' runs (issue 14; runtime.design.predicted
for the rest): the loop model with the chain's own learning block in it.

ILC (lab 12): every trial runs the preset's reference from the trial's start, the learnt
correction on the position reference during the learning window, the rest at the start under
feedback; between trials the chain's own learner (runtime.design.learning_blocks.build_ilc) learns from the
predicted error. The loop is linear, so the run is the response to the nominal reference plus
that of the corrections, each trial's added by convolution with the loop model's impulse
response from the correction to the motor position. On `sim-paper` (the model's own exact
discretisation) the predicted error of every trial is the measured one.

Repetitive control (lab 11): the ripple, cogging, imbalance and Coulomb friction of the rig
(sim.torque_ripple, cogging, load_imbalance, coulomb_friction) are periodic in the motor and
load angles, which the linear model does not hold. The prediction evaluates them along the
path the loop model predicts without them (the reference's motion through the loop), as
torques on the masses (held over each period, as the simulator applies them) and runs the
loop model with the chain's own RC block in it, cycle by cycle. What that leaves out: the
torques' dependence on the run's own position error (the angle the ripple sees moves with
it: side bands of every harmonic, the part of the error the RC's harmonics do not hold),
sticking at rest, the torque limit.
"""

from __future__ import annotations


import control
import numpy as np
from scipy.signal import fftconvolve

from runtime.config.load import Experiment
from runtime.config.schema import PlantParams
from runtime.design import loopmodel, predicted
from runtime.design.learning_blocks import build_ilc, build_repetitive, without_learning
from runtime.design.discretisation import discretise


def predict_learning(experiment: Experiment, cycles: int, origin_rad: tuple[float, float],
                     plant: PlantParams | None) -> predicted.Prediction:
    """The Prediction of a run with repetitive control or ILC (see the module docstring)."""
    preset = experiment.preset
    if preset.feedforward is not None or preset.prefilter is not None:
        return predicted.Prediction(why_not=f"{preset.name}: the loop model does not hold a learning controller "
                                            "with a feedforward or prefilter (the correction's path through them)")
    plant, model = predicted.prediction_plant(experiment, plant)
    if preset.ilc is not None:
        return predicted.Prediction(_ilc_signals(experiment, cycles, origin_rad, plant), model)
    rig = "the rig's ripple, cogging, imbalance and friction along the path predicted without them"
    return predicted.Prediction(_rc_signals(experiment, cycles, origin_rad, plant),
                                f"{model}, {rig} (not their dependence on the run's own error)")


# --------------------------------------------------------------------------- ILC


def _trial_clock(experiment: Experiment, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(trial index, time within the trial, sample of the learning window or -1) at each t,
    as runtime.stages.CourseStages._trial_time computes them."""
    spec, dt = experiment.preset.ilc, experiment.rig.period_s
    period = spec.trial_s + spec.rest_s
    trial = np.floor(t / period + 1e-9).astype(int)
    local = t - trial * period
    sample = (local / dt + 0.5).astype(int)
    samples = int(round(spec.trial_s / dt))
    return trial, local, np.where(sample < samples, sample, -1)


def _nominal(experiment: Experiment, plant: PlantParams, t: np.ndarray, local: np.ndarray):
    """(inputs, outputs, torque) of the loop under the trial-local reference, no correction."""
    dt = experiment.rig.period_s
    spec = loopmodel.loop_spec(without_learning(experiment).preset, dt)
    inputs = predicted.run_inputs(experiment, local)
    if experiment.preset.load_torque is not None:  # the disturbance runs on the run's clock, not the trial's
        inputs = predicted._Inputs(inputs.value, inputs.rate, inputs.accel, inputs.recorded_position,  # noqa: SLF001
                                   inputs.feedforward_nm, predicted.run_inputs(experiment, t).load_nm)
    command = predicted.reference_command(experiment, spec, inputs, t)  # noqa: SLF001
    y, torque = predicted._closed_loop_response(plant, spec, dt, t, command, inputs.load_nm)  # noqa: SLF001
    return spec, inputs, y, torque


def first_trial_error(experiment: Experiment, plant: PlantParams) -> np.ndarray:
    """The predicted error of the first trial's learning window (feedback alone, from rest)."""
    dt = experiment.rig.period_s
    samples = int(round(experiment.preset.ilc.trial_s / dt))
    t = np.arange(samples) * dt
    _, inputs, y, _ = _nominal(experiment, plant, t, t)
    return inputs.value - y[0]


def _ilc_signals(experiment: Experiment, cycles: int, origin_rad: tuple[float, float],
                 plant: PlantParams) -> dict[str, np.ndarray]:

    dt = experiment.rig.period_s
    t = np.arange(cycles) * dt
    trial, local, sample = _trial_clock(experiment, t)
    spec, inputs, y, _ = _nominal(experiment, plant, t, local)
    impulse = _impulse(loopmodel.correction_system(plant, spec, dt), cycles, dt)
    learner = build_ilc(experiment)
    correction = np.zeros(cycles)
    pm_corrected = np.zeros(cycles)
    for j in range(int(trial[-1]) + 1 if cycles else 0):
        window = np.nonzero((trial == j) & (sample >= 0))[0]
        if j > 0:  # the chain learns at the new trial's first cycle from the last one's error
            learner.learn()
            table = np.asarray(learner.table)[sample[window]]
            correction[window] = table
            if len(window):
                pm_corrected[window[0]:] += fftconvolve(table, impulse)[: cycles - window[0]]
        error = inputs.value[window] - y[0][window] - pm_corrected[window]
        for k, e in zip(sample[window], error):
            learner.record(int(k), float(e))
    corrected = predicted._Inputs(inputs.value + correction, inputs.rate, inputs.accel,  # noqa: SLF001
                                  inputs.recorded_position, inputs.feedforward_nm, inputs.load_nm)
    command = predicted.reference_command(experiment, spec, corrected, t)  # noqa: SLF001
    y, torque = predicted._closed_loop_response(plant, spec, dt, t, command, inputs.load_nm)  # noqa: SLF001
    out = predicted.signal_channels(experiment, spec, t, y, torque, corrected, origin_rad)  # noqa: SLF001
    out["error.position_rad"] = inputs.value - y[0]  # the preset's reference, not the corrected one (publish)
    out["ilc.correction_rad"] = correction
    return out


def _impulse(system: control.StateSpace, cycles: int, dt: float) -> np.ndarray:
    u = np.zeros(cycles)
    if cycles:
        u[0] = 1.0
    return np.asarray(control.forced_response(system, T=np.arange(cycles) * dt, U=u, squeeze=False).outputs)[0]


# ---------------------------------------------------------------- repetitive control


def rig_torques(experiment: Experiment, pm_rad: np.ndarray, pl_rad: np.ndarray, wm_rad_s: np.ndarray,
                wl_rad_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(motor, load) torques [N*m] of the rig's ripple, cogging, imbalance and Coulomb
    friction along a path (runtime.backends.sim: amplitude * sin(order * angle + phase))."""
    sim = experiment.rig.sim
    motor = np.zeros(len(pm_rad))
    for h in list(sim.cogging) + list(sim.torque_ripple):  # the drive is on during the run
        motor += h.amplitude_nm * np.sin(h.order * pm_rad + h.phase_rad)
    load = np.zeros(len(pl_rad))
    if sim.load_imbalance is not None:
        load += sim.load_imbalance.amplitude_nm * np.sin(pl_rad + sim.load_imbalance.phase_rad)
    if sim.coulomb_friction is not None:  # at speed: the Coulomb level against the motion
        motor -= sim.coulomb_friction.motor_nm * np.sign(np.where(np.abs(wm_rad_s) > 1e-6, wm_rad_s, 0.0))
        load -= sim.coulomb_friction.load_nm * np.sign(np.where(np.abs(wl_rad_s) > 1e-6, wl_rad_s, 0.0))
    return motor, load


def _plant_with_extra(plant: PlantParams, dt: float) -> control.StateSpace:
    """(motor cmd, load cmd, motor extra, load extra) -> (pm, wm, pl, wl): the extra torques
    act on the masses directly, held over the period (the simulator's gamma_extra)."""
    commands = predicted.plant2_ss(plant, dt)
    model = discretise(plant, dt)
    c = np.zeros((4, len(model.states)))
    for row, name in enumerate(loopmodel.OUTPUTS):
        c[row, model.states.index(name)] = 1.0
    extra = control.ss(model.phi, model.gamma_extra, c, np.zeros((4, 2)), dt)
    both = control.append(commands, extra)
    return control.ss(both.A, both.B, np.hstack([commands.C, c]), np.zeros((4, 4)), dt)


def _rc_signals(experiment: Experiment, cycles: int, origin_rad: tuple[float, float],
                plant: PlantParams) -> dict[str, np.ndarray]:

    dt = experiment.rig.period_s
    t = np.arange(cycles) * dt
    spec = loopmodel.loop_spec(without_learning(experiment).preset, dt)
    inputs = predicted.run_inputs(experiment, t)
    command = predicted.reference_command(experiment, spec, inputs, t)  # noqa: SLF001
    y0, _ = predicted._closed_loop_response(plant, spec, dt, t, command, inputs.load_nm)  # noqa: SLF001
    em, el = rig_torques(experiment, origin_rad[0] + y0[0], origin_rad[1] + y0[2], y0[1], y0[3])
    k = loopmodel.controller_ss(spec, dt)
    k4 = control.ss(k.A, k.B, np.vstack([k.C, np.zeros((3, k.C.shape[1]))]),
                    np.vstack([k.D, np.zeros((3, 4))]), dt)
    closed = control.feedback(_plant_with_extra(plant, dt), k4, sign=+1)
    u = np.vstack([command, inputs.load_nm, em, el])
    y, rc_torque = _run_with_rc(closed, build_repetitive(experiment), experiment.preset.repetitive.start_s,
                                t, u, inputs.value, spec)
    feedback = np.asarray(control.forced_response(k, T=t, U=y, squeeze=False).outputs)[0]
    out = predicted.signal_channels(experiment, spec, t, y, command + feedback + rc_torque, inputs, origin_rad)  # noqa: SLF001
    out["repetitive.torque_nm"] = rc_torque
    return out


def _run_with_rc(closed: control.StateSpace, rc, start_s: float, t: np.ndarray, u: np.ndarray,
                 velocity_ref: np.ndarray, spec: loopmodel.LoopSpec) -> tuple[np.ndarray, np.ndarray]:
    """The closed loop cycle by cycle with the RC block's torque added to the motor command
    (it sees r - w, w the drive's velocity or the motor encoder's, as CourseStages does)."""
    a, b, c = (np.asarray(m, dtype=float) for m in (closed.A, closed.B, closed.C))
    x = np.zeros(a.shape[0])
    y = np.zeros((4, len(t)))
    v = np.zeros(len(t))
    encoder = None
    if spec.encoder_cutoff_hz is not None:
        from runtime.blocks.estimators import EncoderVelocity

        encoder = EncoderVelocity(spec.encoder_cutoff_hz, float(t[1] - t[0]) if len(t) > 1 else 1e-3)
        encoder.reset(0.0)
    for i in range(len(t)):
        y[:, i] = c @ x
        w = y[1, i] if encoder is None else encoder.update(float(y[0, i]))
        if not rc._on and t[i] >= start_s:  # noqa: SLF001 - as CourseStages.reference_at starts it
            rc.start()
        v[i] = rc.update(float(velocity_ref[i] - w))
        ui = u[:, i].copy()
        ui[0] += v[i]
        x = a @ x + b @ ui
    return y, v
