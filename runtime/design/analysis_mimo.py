"""The two-motor modal controller (runtime.blocks.mimo.ModalTwoMotor) in the loop model:
lab 10 before and beside the run (issue 14).

The controller, from the plant's outputs (pm, wm, pl, wl) to both torque commands, as the
chain runs it (runtime.experiment, runtime.stages): v the fed-back velocity (the drive's or
the encoder difference's on the preset's feedback side, through the measurement filter),
w_l the load drive's velocity, s_m = Im/J, s_l = Il/J on the rig's inertias (build_mimo):

    rigid = s_m v + s_l w_l
    total = -(PI + D) rigid                    the preset's PID (D on the measurement)
    tau_m = CF (s_m total - c (v - w_l))       CF: the control-action filter, motor only
    tau_l = s_l total + c (v - w_l)            added to the second motor's disturbance

The controller's feedback and torque filters are not in the chain with MIMO (the PID runs
bare), so they are not in the model either; the torque clamps are left out (linear model).
The reference r enters through PI alone: tau_m, tau_l += (CF s_m, s_l) PI r.

A two-input loop: each input's loop is broken with the other one closed. The summary's
margins and Ms are the MOTOR input's, L_m = -(G_mm + G_ml G_lm / (1 - G_ll)) with G = K P;
the load input's, L_l likewise, and the largest singular value of the input sensitivity
(I - G)^-1 are the kind's own figures. Without delay and lag the damper c alone gives the
twist mode the damping c (1/Im + 1/Il) / (2 w_n), w_n^2 = k (1/Im + 1/Il) (the block's
docstring); the closed-loop poles say how much of it the delay and lag leave.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import control
import numpy as np

from runtime.config.load import Experiment
from runtime.config.schema import PlantParams
from runtime.design import loopmodel, twoinput
from runtime.design.analysis_result import LoopAnalysis, margins, prefilter_tf
from runtime.design.predicted import Prediction, signal_channels, plant2_ss, prediction_plant, run_inputs

WORDS = "the two-motor MIMO controller"
OUTPUT = (3, "load.velocity_rad_s")  # the controlled output the steps show: the load, the lesson's side
Figures = tuple[tuple[str, str, float | None, str], ...]  # LoopAnalysis.kind_figures


def shares(experiment: Experiment) -> tuple[float, float]:
    """(Im/J, Il/J) on the rig's inertias, as runtime.stages.build_mimo splits the torque."""
    plant = experiment.rig.plant
    total = plant.motor_inertia_kg_m2 + plant.total_load_inertia_kg_m2
    return plant.motor_inertia_kg_m2 / total, plant.total_load_inertia_kg_m2 / total


def pid_ss(spec: loopmodel.LoopSpec, dt_s: float, on_reference: bool) -> control.StateSpace:
    """runtime.blocks.pid.Pid as a system: on the measurement (kp + I + D, negated), or on
    the reference (kp + I: the derivative acts on the measurement only)."""
    z = twoinput.z_tf(dt_s)
    pi = spec.kp + spec.ki * dt_s * z / (z - 1.0)
    if on_reference:
        return control.ss(pi)
    alpha = -math.expm1(-dt_s / spec.derivative_filter_s)
    d = spec.kd * alpha * (z - 1.0) / (dt_s * (z - (1.0 - alpha)))
    return control.ss(control.minreal(-(pi + d), verbose=False))


def _with_control_filter(spec: loopmodel.LoopSpec, dt_s: float) -> control.StateSpace:
    """(tau_m, tau_l) -> (CF tau_m, tau_l)."""
    cf = control.ss(loopmodel.filter_tf(spec.control_filter, dt_s))
    return control.append(cf, twoinput.gain_ss(np.eye(1), dt_s))


def mimo_controller_ss(experiment: Experiment, spec: loopmodel.LoopSpec, dt_s: float) -> control.StateSpace:
    """(pm, wm, pl, wl) -> (tau_m, tau_l), the feedback part (reference 0); one set of states."""
    s_m, s_l = shares(experiment)
    c = experiment.preset.mimo.twist_damping_nm_s_per_rad
    measurement = control.ss(loopmodel.filter_tf(spec.measurement_filter, dt_s))
    v = control.series(twoinput.velocity_path(spec, dt_s, spec.feedback_side), measurement)
    sensed = twoinput.stack(v, _load_drive_velocity(dt_s))
    modal = control.series(sensed, twoinput.gain_ss([[s_m, s_l], [1.0, -1.0]], dt_s))  # (rigid, v - w_l)
    pid = control.append(pid_ss(spec, dt_s, on_reference=False), twoinput.gain_ss(np.eye(1), dt_s))  # (total, v - w_l)
    split = twoinput.gain_ss([[s_m, -c], [s_l, c]], dt_s)
    return control.series(modal, pid, split, _with_control_filter(spec, dt_s))


def _load_drive_velocity(dt_s: float) -> control.StateSpace:
    """(pm, wm, pl, wl) -> w_l: the load drive's velocity (CourseStages.measure), always the drive's."""
    return twoinput.gain_ss([[0.0, 0.0, 0.0, 1.0]], dt_s)


def reference_path(experiment: Experiment, spec: loopmodel.LoopSpec, dt_s: float) -> control.StateSpace:
    """r -> (tau_m, tau_l): the PI on the reference, split in proportion to the inertias."""
    s_m, s_l = shares(experiment)
    split = control.series(pid_ss(spec, dt_s, on_reference=True), twoinput.gain_ss([[s_m], [s_l]], dt_s))
    return control.series(split, _with_control_filter(spec, dt_s))


def input_loops(p: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """From P (4, 2, n) and K (2, 4, n) on a grid: the motor input's loop gain, the load
    input's (each broken with the other closed) and the largest singular value of (I - K P)^-1."""
    g = np.einsum("ijn,jkn->nik", k, p)  # (n, 2, 2)
    g_mm, g_ml, g_lm, g_ll = g[:, 0, 0], g[:, 0, 1], g[:, 1, 0], g[:, 1, 1]
    motor = -(g_mm + g_ml * g_lm / (1.0 - g_ll))
    load = -(g_ll + g_lm * g_ml / (1.0 - g_mm))
    sigma = np.linalg.svd(np.linalg.inv(np.eye(2) - g), compute_uv=False)[:, 0]
    return motor, load, sigma


def analyze_mimo(experiment: Experiment, plant: PlantParams | None = None, points: int = 2000,
                 step_s: float = 0.5) -> LoopAnalysis:
    """The loop analysis of a preset with the two-motor controller, on `plant` (default the rig's)."""
    reason = twoinput.combination_reason(experiment, "mimo", WORDS)
    if reason is not None:
        return LoopAnalysis(experiment.preset.name, covered=False, note=reason)
    plant = plant or experiment.rig.plant
    dt = experiment.rig.period_s
    spec = loopmodel.loop_spec(experiment.preset, dt)
    p, k = plant2_ss(plant, dt), mimo_controller_ss(experiment, spec, dt)

    def loops(w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return input_loops(twoinput.response(p, dt, w), twoinput.response(k, dt, w))

    omega = np.geomspace(0.1, 0.999 * math.pi / dt, points)
    motor, load, sigma = loops(omega)
    closed = control.feedback(p, k, sign=+1)  # (tau_m, tau_l) added -> (pm, wm, pl, wl)
    reference = control.series(_prefiltered(experiment, spec, dt), closed)
    out, output = OUTPUT
    t = twoinput.step_time(dt, step_s)
    steps = (t, twoinput.forced(reference, t, np.ones(len(t)))[out],
             twoinput.forced(closed, t, np.vstack([np.ones(len(t)), np.zeros(len(t))]))[out])
    figures = (_load_loop_figures(load, omega, lambda w: loops(w)[1]) + _sigma_figures(sigma, omega)
               + _twist_figures(experiment, plant) + _load_step_figures(experiment, plant, spec, k, dt))
    return twoinput.loop_figures(
        experiment.preset.name, "the loop broken at the motor's torque input, the second motor's loop closed",
        omega, motor, lambda w: loops(w)[0], twoinput.poles(p, k), dt, twoinput.response(reference, dt, omega)[out, 0],
        output, steps, figures)


def _prefiltered(experiment: Experiment, spec: loopmodel.LoopSpec, dt_s: float) -> control.StateSpace:

    return control.series(control.ss(prefilter_tf(experiment, dt_s)), reference_path(experiment, spec, dt_s))


def _load_loop_figures(load: np.ndarray, omega: np.ndarray, evaluate: Callable) -> Figures:
    gm, w_pc, pm, w_gc = margins(load, omega, evaluate)
    ms = np.abs(1.0 / (1.0 + load))
    return (("load_input_phase_margin_deg", "second motor's input (the motor's loop closed): phase margin", pm, "deg"),
            ("load_input_gain_crossover_rad_s", "  at", w_gc, "rad/s"),
            ("load_input_gain_margin_db", "  gain margin", gm, "dB"),
            ("load_input_phase_crossover_rad_s", "  at", w_pc, "rad/s"),
            ("load_input_sensitivity_peak", "  sensitivity peak Ms", float(np.max(ms)), ""))


def _sigma_figures(sigma: np.ndarray, omega: np.ndarray) -> Figures:
    peak = int(np.argmax(sigma))
    return (("sensitivity_sigma_peak", "largest singular value of the 2x2 input sensitivity", float(sigma[peak]), ""),
            ("sensitivity_sigma_peak_rad_s", "  at", float(omega[peak]), "rad/s"))


def twist_damping_closed_form(experiment: Experiment, plant: PlantParams) -> tuple[float, float]:
    """(w_n [rad/s], damping) of the twist mode with the damper c across the shaft (and the
    shaft's own b), no delay, lag or viscous friction: the block docstring's closed form."""
    flexibility = 1.0 / plant.motor_inertia_kg_m2 + 1.0 / plant.total_load_inertia_kg_m2
    wn = math.sqrt(plant.shaft_stiffness_nm_per_rad * flexibility)
    c = experiment.preset.mimo.twist_damping_nm_s_per_rad + plant.shaft_damping_nm_s_per_rad
    return wn, c * flexibility / (2.0 * wn)


def _twist_figures(experiment: Experiment, plant: PlantParams) -> Figures:
    wn, zeta = twist_damping_closed_form(experiment, plant)
    return (("twist_damping_no_delay", "twist damping c (1/Im + 1/Il)/(2 w_n), no delay or lag", zeta, ""),
            ("twist_frequency_no_delay_rad_s", "  at w_n", wn, "rad/s"))


def _load_step_figures(experiment: Experiment, plant: PlantParams, spec: loopmodel.LoopSpec,
                       k: control.StateSpace, dt_s: float) -> Figures:
    """The peak load velocity error after a load-torque step, both motors and one (the PI alone)."""
    t = twoinput.step_time(dt_s, 1.0)
    u = np.vstack([np.zeros(len(t)), np.ones(len(t))])
    p2 = plant2_ss(plant, dt_s)
    both = twoinput.forced(control.feedback(p2, k, sign=+1), t, u)[3]
    one = twoinput.forced(control.feedback(p2, twoinput.pad_load_row(loopmodel.controller_ss(spec, dt_s)), sign=+1),
                          t, u)[3]
    return (("load_step_peak_error_rad_s_per_nm", "load-torque step: peak load velocity error, both motors",
             twoinput.peak_abs(both), "rad/s per N*m"),
            ("load_step_peak_error_one_motor_rad_s_per_nm", "  and one motor (the PI of lab 1)",
             twoinput.peak_abs(one), "rad/s per N*m"))


def predict_mimo(experiment: Experiment, cycles: int, origin_rad: tuple[float, float] = (0.0, 0.0),
                 plant: PlantParams | None = None) -> Prediction:
    """The predicted signals of a run with both motors (runtime.design.analysis.predict_signals)."""
    reason = twoinput.combination_reason(experiment, "mimo", WORDS)
    if reason is not None:
        return Prediction(why_not=reason)
    plant, model = prediction_plant(experiment, plant)
    dt = experiment.rig.period_s
    t = np.arange(cycles) * dt
    spec = loopmodel.loop_spec(experiment.preset, dt)
    inputs = run_inputs(experiment, t)
    drive = np.zeros((2, len(t)))
    if np.any(inputs.value):
        drive = twoinput.forced(reference_path(experiment, spec, dt), t, inputs.value)
    drive[0] += inputs.feedforward_nm  # added after the control-action filter (CourseStages.control)
    k = mimo_controller_ss(experiment, spec, dt)
    closed = control.feedback(plant2_ss(plant, dt), k, sign=+1)
    unstable = twoinput.unstable_reason(experiment, closed)
    if unstable is not None:
        return Prediction(why_not=unstable)
    y = twoinput.forced(closed, t, drive + np.vstack([np.zeros(len(t)), inputs.load_nm]))
    torques = drive + twoinput.forced(k, t, y)
    signals = signal_channels(experiment, spec, t, y, torques[0], inputs, origin_rad)
    signals["load.torque_cmd_nm"] = inputs.load_nm + torques[1]  # the disturbance plus the second motor's share
    return Prediction(signals, model)
