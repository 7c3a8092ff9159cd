"""The disturbance observer (runtime.blocks.dob) in the loop model: lab 9 before and beside
the run (issue 14).

The block, written as the discrete system it realises (inputs u_c, the command the PI chain
hands it, and w, the motor-side velocity the chain measures; output u, the torque to the
drive), with the state x = (d^[k-1], u_a[k-1], u[k-1], w[k-1]):

    raw  = J (w - w_prev) / dt - u_a                 the acceleration the nominal model misses
    d^   = (1 - q) d^_prev + q raw                   Q, q = lowpass1_alpha(cutoff_hz, dt)
    u    = u_c - d^
    u_a' = u_a + g (f u_prev + (1 - f) u - u_a)      nominal lag g = 1 - exp(-dt/lag), delay f = delay/dt

J, the lag and the delay are those of the DOB's design plant (`disturbance_observer.model`,
default the rig's), as runtime.stages.build_dob gives them. The torque clamp is left out (the
linear model has none). The controller is then u = DOB(K y, W y): K the preset's PI chain
(runtime.design.loopmodel.controller_ss), W the motor-side velocity; the loop is broken at
the plant input with the DOB inside the controller, L = -DOB(K, W) P.

The lab's point is the load-torque step from the second motor: the peak motor velocity
error with the DOB and with the PI alone (its baseline, `disturbance_observer: null`), both
on the same plant. The rigid nominal model does not know the shaft: raising Q's cutoff
towards the flexible mode takes damping from it, which the flexible mode's damping shows
beside the PI alone's.
"""

from __future__ import annotations

import math

import control
import numpy as np

from runtime.config.load import Experiment
from runtime.config.schema import PlantParams, StepRef
from runtime.design import loopmodel, twoinput
from runtime.design.analysis_result import LoopAnalysis, prefilter_tf
from runtime.design.models import design_plant
from runtime.design.predicted import Prediction, signal_channels, reference_command, plant2_ss, prediction_plant, run_inputs
from runtime.blocks.filters import lowpass1_alpha

WORDS = "the disturbance observer"


def dob_ss(inertia_kg_m2: float, cutoff_hz: float, lag_s: float, delay_s: float, dt_s: float) -> control.StateSpace:
    """(u_c, w) -> u of runtime.blocks.dob.DisturbanceObserver (see the module docstring)."""
    q = lowpass1_alpha(cutoff_hz, dt_s)
    g = -math.expm1(-dt_s / lag_s) if lag_s > 0.0 else 1.0
    f = delay_s / dt_s
    jd = inertia_kg_m2 / dt_s
    c = np.array([[-(1.0 - q), q, 0.0, q * jd]])  # u = c x + d (u_c, w)
    d = np.array([[1.0, -q * jd]])
    a = np.zeros((4, 4))
    b = np.zeros((4, 2))
    a[0] = [1.0 - q, -q, 0.0, -q * jd]  # d^' = d^ of this cycle
    b[0] = [0.0, q * jd]
    a[1] = g * (1.0 - f) * c[0] + np.array([0.0, 1.0 - g, g * f, 0.0])  # u_a'
    b[1] = g * (1.0 - f) * d[0]
    a[2], b[2] = c[0], d[0]  # u_prev' = u
    b[3] = [0.0, 1.0]  # w_prev' = w
    return control.ss(a, b, c, d, dt_s)


def experiment_dob_ss(experiment: Experiment) -> control.StateSpace:
    """The preset's DOB on its design plant, as runtime.stages.build_dob builds it."""
    spec, rig = experiment.preset.disturbance_observer, experiment.rig
    nominal = design_plant(spec.model, rig, experiment.preset_path)
    inertia = nominal.motor_inertia_kg_m2 + nominal.total_load_inertia_kg_m2
    return dob_ss(inertia, spec.cutoff_hz, nominal.current_loop_lag_s, nominal.network_delay_s, rig.period_s)


def controller_with_dob(spec: loopmodel.LoopSpec, dob: control.StateSpace, dt_s: float) -> control.StateSpace:
    """(pm, wm, pl, wl) -> u: the PI chain's command and the motor velocity through the DOB."""
    chain = loopmodel.controller_ss(spec, dt_s)
    return control.series(twoinput.stack(chain, twoinput.velocity_path(spec, dt_s, "motor")), dob)


def analyze_dob(experiment: Experiment, plant: PlantParams | None = None, points: int = 2000,
                step_s: float = 0.5) -> LoopAnalysis:
    """The loop analysis of a preset with a disturbance observer, on `plant` (default the rig's)."""
    reason = twoinput.combination_reason(experiment, "disturbance_observer", WORDS)
    if reason is not None:
        return LoopAnalysis(experiment.preset.name, covered=False, note=reason)
    plant = plant or experiment.rig.plant
    dt = experiment.rig.period_s
    spec = loopmodel.loop_spec(experiment.preset, dt)
    dob = experiment_dob_ss(experiment)
    k = controller_with_dob(spec, dob, dt)
    p = loopmodel.plant_ss(plant, dt)
    omega = np.geomspace(0.1, 0.999 * math.pi / dt, points)

    def evaluate(w: np.ndarray) -> np.ndarray:
        return -twoinput.response(control.series(p, k), dt, w)[0, 0]

    closed = control.feedback(p, k, sign=+1)  # torque at the drive -> (pm, wm, pl, wl)
    out, output = (1, "motor.velocity_rad_s") if spec.feedback_side == "motor" else (3, "load.velocity_rad_s")
    reference = control.series(_reference_path(experiment, spec, dob, dt), closed)
    t = twoinput.step_time(dt, step_s)
    steps = (t, twoinput.forced(reference, t, np.ones(len(t)))[out], twoinput.forced(closed, t, np.ones(len(t)))[out])
    return twoinput.loop_figures(
        experiment.preset.name, "the loop broken at the drive's torque input, the DOB inside the controller",
        omega, evaluate(omega), evaluate, twoinput.poles(p, k), dt, twoinput.response(reference, dt, omega)[out, 0],
        output, steps, _figures(experiment, plant, spec, k, dt, max(step_s, 1.0)))


def _reference_path(experiment: Experiment, spec: loopmodel.LoopSpec, dob: control.StateSpace,
                    dt_s: float) -> control.StateSpace:
    """Reference -> torque at the drive: the prefilter, the PI chain, then the DOB's u_c input."""

    path = control.ss(loopmodel._velocity_path(spec, dt_s) * prefilter_tf(experiment, dt_s))  # noqa: SLF001
    return control.series(path, dob[:, 0])


def _figures(experiment: Experiment, plant: PlantParams, spec: loopmodel.LoopSpec, k: control.StateSpace,
             dt_s: float, duration_s: float) -> tuple[tuple[str, str, float | None, str], ...]:
    """The load-torque step (the second motor's, through its own current loop and delay):
    the peak motor velocity error with the DOB and with the PI alone, per N*m and for the
    preset's step; the flexible mode's damping with the PI alone."""
    alone = loopmodel.controller_ss(spec, dt_s)
    t = twoinput.step_time(dt_s, duration_s)
    peaks = []
    for controller in (k, alone):
        closed = control.feedback(plant2_ss(plant, dt_s), twoinput.pad_load_row(controller), sign=+1)
        peaks.append(twoinput.peak_abs(twoinput.forced(closed, t, np.vstack([np.zeros(len(t)), np.ones(len(t))]))[1]))
    modes = [m for m in loopmodel.continuous_modes(twoinput.poles(loopmodel.plant_ss(plant, dt_s), alone), dt_s)
             if 40.0 <= m[0] <= 1500.0]
    rows = [("load_step_peak_error_rad_s_per_nm", "load-torque step: peak motor velocity error with the DOB",
             peaks[0], "rad/s per N*m"),
            ("load_step_peak_error_pi_alone_rad_s_per_nm", "  and with the PI alone", peaks[1], "rad/s per N*m")]
    step = experiment.preset.load_torque
    if isinstance(step, StepRef):
        rows.append(("preset_load_step_peak_error_rad_s", f"  the preset's {step.value:g} N*m step: with the DOB",
                     abs(step.value) * peaks[0], "rad/s"))
        rows.append(("preset_load_step_peak_error_pi_alone_rad_s", "  and with the PI alone",
                     abs(step.value) * peaks[1], "rad/s"))
    rows.append(("flexible_mode_damping_pi_alone", "flexible-mode damping with the PI alone",
                 min(m[1] for m in modes) if modes else None, ""))
    return tuple(rows)


def predict_dob(experiment: Experiment, cycles: int, origin_rad: tuple[float, float] = (0.0, 0.0),
                plant: PlantParams | None = None) -> Prediction:
    """The predicted signals of a run with the DOB (runtime.design.analysis.predict_signals)."""
    reason = twoinput.combination_reason(experiment, "disturbance_observer", WORDS)
    if reason is not None:
        return Prediction(why_not=reason)
    plant, model = prediction_plant(experiment, plant)
    dt = experiment.rig.period_s
    t = np.arange(cycles) * dt
    spec = loopmodel.loop_spec(experiment.preset, dt)
    dob = experiment_dob_ss(experiment)
    inputs = run_inputs(experiment, t)
    command = reference_command(experiment, spec, inputs, t)  # u_c of the references (and feedforward)
    drive = twoinput.forced(dob[:, 0], t, command)[0] if np.any(command) else np.zeros(len(t))
    k = controller_with_dob(spec, dob, dt)
    closed = control.feedback(plant2_ss(plant, dt), twoinput.pad_load_row(k), sign=+1)
    unstable = twoinput.unstable_reason(experiment, closed)
    if unstable is not None:
        return Prediction(why_not=unstable)
    y = twoinput.forced(closed, t, np.vstack([drive, inputs.load_nm]))
    torque = drive + twoinput.forced(k, t, y)[0]
    return Prediction(signal_channels(experiment, spec, t, y, torque, inputs, origin_rad), model)

