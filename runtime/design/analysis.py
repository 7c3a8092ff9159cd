"""Loop analysis on a model: what the plant's model predicts for a preset's loop at its
current parameters, before it runs (or before a new gain is applied).

The loop is the one `runtime.design.loopmodel` builds (the simulator's own exact
discretisation, the controller's blocks as the transfer functions they realise), broken at
the plant input: L(z) = -K(z) P(z), the return difference 1 + L, the sensitivity
S = 1 / (1 + L). From it: the gain and phase margins with their crossover frequencies, the
sensitivity peak Ms, the closed-loop poles as (frequency, damping) with the flexible mode,
the bandwidth of the reference response, and the predicted reference step and torque-step
responses. A prefilter (a notch or biquad of eq. (8) on the reference) shapes the
reference response but not the loop.

Covered: the velocity PI(D) and the position/velocity cascade with their feedback, torque,
measurement and control-action filters and the velocity source (drive or encoder), collocated
or not; the disturbance observer inside that loop (runtime.design.analysis_dob) and the
two-motor modal controller (runtime.design.analysis_mimo: the margins of the motor's input
with the second motor's loop closed, the second motor's input and the singular-value peak
in `kind_figures`). Repetitive control and ILC (runtime.design.analysis_learning): the
feedback loop underneath, with the learning filter's convergence condition (`learning`).
State feedback with a full or reduced-order observer and the H-infinity / H2 controller:
runtime.design.analysis_statespace, each written as the discrete system its block computes
(lab 8 `lqr-observer`: Ms 23, phase margin 2.7 deg, gain margin 0.4 dB, the LQG loop's
missing robustness; lab 8b `hinf-mixed`: Ms 1.59, 51 deg, 9.5 dB). Every controller kind a
preset can name is covered; a combination a kind's model does not hold (e.g. a DOB beside
the MIMO controller) and identification runs are reported as not covered, with the
reason, never with numbers of another loop.

This module is the entry to both of the loop model's answers, whatever the controller kind:
`analyze` and `predict_signals` pick the kind's module; those build on
runtime.design.analysis_result and predicted.py's inputs, and import nothing of this one.
"""

from __future__ import annotations

import math

import control
import numpy as np

from runtime.config.load import Experiment
from runtime.config.schema import PlantParams
from runtime.design import (analysis_dob, analysis_learning, analysis_mimo, analysis_statespace, loopmodel, predicted,
                            predicted_learning)
from runtime.design.analysis_result import (HOLDING_LOOP, LoopAnalysis, margins, not_covered_reason,
                                              prefilter_tf)
from runtime.design.learning_blocks import without_learning
from runtime.design.predicted import Prediction


def predict_signals(experiment: Experiment, cycles: int, origin_rad: tuple[float, float] = (0.0, 0.0),
                    plant: PlantParams | None = None) -> Prediction:
    """The predicted signals of `cycles` cycles of the run, positions from `origin_rad`
    (motor, load: where the bench stood at the start), from the model of its controller kind."""
    reason = not_covered_reason(experiment)
    if reason is not None:
        return Prediction(why_not=reason)
    preset = experiment.preset
    if preset.mimo is not None:
        return analysis_mimo.predict_mimo(experiment, cycles, origin_rad, plant)
    if preset.disturbance_observer is not None:
        return analysis_dob.predict_dob(experiment, cycles, origin_rad, plant)
    if preset.repetitive is not None or preset.ilc is not None:  # the learning block in the loop model
        return predicted_learning.predict_learning(experiment, cycles, origin_rad, plant)
    if preset.state_feedback is not None or preset.robust is not None:
        return analysis_statespace.predict_state_space(experiment, cycles, origin_rad, plant)
    return predicted.predict_loop(experiment, cycles, origin_rad, plant)


def analyze(experiment: Experiment, plant: PlantParams | None = None, points: int = 2000,
            step_s: float = 0.5) -> LoopAnalysis:
    """The loop analysis of an experiment's loop on `plant` (default: the rig's)."""
    preset = experiment.preset
    if preset.repetitive is not None or preset.ilc is not None:  # the feedback underneath, and the learning's condition
        return analysis_learning.with_learning(analyze(without_learning(experiment), plant, points, step_s),
                                               experiment, plant)
    if preset.mimo is not None:
        return analysis_mimo.analyze_mimo(experiment, plant, points, step_s)
    if preset.disturbance_observer is not None:
        return analysis_dob.analyze_dob(experiment, plant, points, step_s)
    if preset.state_feedback is not None or preset.robust is not None:
        return analysis_statespace.analyze_state_space(experiment, plant, points, step_s)
    rig = experiment.rig
    plant = plant or rig.plant
    dt = rig.period_s
    spec = loopmodel.loop_spec(experiment.preset, dt)
    omega = np.geomspace(0.1, 0.999 * math.pi / dt, points)
    loop = loop_gain(plant, spec, dt, omega)
    poles = loopmodel.closed_loop_poles(plant, spec, dt)
    stable = loopmodel.is_stable(poles)
    modes = tuple(loopmodel.continuous_modes(poles, dt))
    flexible = [m for m in modes if 40.0 <= m[0] <= 1500.0]
    gm, w_pc, pm, w_gc = margins(loop, omega, lambda w: loop_gain(plant, spec, dt, w))
    sensitivity = np.abs(1.0 / (1.0 + loop))
    peak = int(np.argmax(sensitivity))
    reference_sys, closed, out, output = _reference_system(experiment, plant, spec, dt)
    reference = _reference_response(reference_sys, out, dt, omega)
    t, step, torque_step = _steps(reference_sys, closed, out, dt, step_s)
    return LoopAnalysis(
        experiment.preset.name, covered=True, note=HOLDING_LOOP if experiment.preset.kind == "identify" else "",
        stable=stable, gain_margin_db=gm, phase_crossover_rad_s=w_pc,
        phase_margin_deg=pm, gain_crossover_rad_s=w_gc, sensitivity_peak=float(sensitivity[peak]),
        sensitivity_peak_rad_s=float(omega[peak]), modes=modes,
        flexible_mode=min(flexible, key=lambda m: m[1]) if flexible else None,
        bandwidth_rad_s=_finite(loopmodel.bandwidth_rad_s(reference, omega)), output=output,
        step_time_s=t, step=step, torque_step=torque_step, omega_rad_s=omega, loop_gain=loop)


def loop_gain(plant: PlantParams, spec: loopmodel.LoopSpec, dt_s: float, omega_rad_s: np.ndarray) -> np.ndarray:
    """L(e^{jw dt}) = -K P, the loop broken at the torque command (negative-feedback sign)."""
    p, k = loopmodel.plant_ss(plant, dt_s), loopmodel.controller_ss(spec, dt_s)
    return -np.asarray(control.series(p, k)(np.exp(1j * omega_rad_s * dt_s))).reshape(-1)


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _reference_system(experiment: Experiment, plant: PlantParams, spec: loopmodel.LoopSpec,
                      dt_s: float) -> tuple[control.StateSpace, control.StateSpace, int, str]:
    """(reference -> outputs, torque added -> outputs, the controlled output's index, its
    channel): the reference enters through the prefilter and the controller's own path
    (the velocity PI, times the position gain in a cascade), the disturbance at the command."""
    p, k = loopmodel.plant_ss(plant, dt_s), loopmodel.controller_ss(spec, dt_s)
    closed = control.feedback(p, k, sign=+1)  # torque added -> (pm, wm, pl, wl)
    z = control.tf([1.0, 0.0], [1.0], dt_s)
    pi = spec.kp + spec.ki * dt_s * z / (z - 1.0)
    path = loopmodel.filter_tf(spec.torque_filter, dt_s) * loopmodel.filter_tf(spec.control_filter, dt_s) * pi
    if spec.position_kp > 0.0:
        path, out, name = path * spec.position_kp, 0, "motor.position_rad"
    elif spec.feedback_side == "motor":
        out, name = 1, "motor.velocity_rad_s"
    else:
        out, name = 3, "load.velocity_rad_s"
    reference = control.series(control.ss(path * prefilter_tf(experiment, dt_s)), closed)
    return reference, closed, out, name


def _reference_response(reference: control.StateSpace, out: int, dt_s: float, omega: np.ndarray) -> np.ndarray:
    response = np.asarray(reference(np.exp(1j * omega * dt_s)))
    return response[out, 0] if response.ndim == 3 else response.reshape(4, -1)[out]


def _steps(reference: control.StateSpace, closed: control.StateSpace, out: int, dt_s: float,
           duration_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The predicted responses of the controlled output to a unit reference step and to a
    1 N*m step added to the torque command (an input disturbance)."""
    n = int(round(duration_s / dt_s)) + 1
    t = np.arange(n) * dt_s
    step = control.forced_response(reference, T=t, U=np.ones(n)).outputs[out]
    torque = control.forced_response(closed, T=t, U=np.ones(n)).outputs[out]
    return t, np.asarray(step), np.asarray(torque)


def format_analysis(a: LoopAnalysis) -> str:
    """A few lines for a person at the terminal."""
    if not a.covered:
        return a.note
    def num(value: float | None, unit: str, fmt: str = ".3g") -> str:
        return "-" if value is None else f"{value:{fmt}} {unit}".rstrip()
    headline = "a STABLE loop" if a.stable else "an UNSTABLE loop"
    if a.learning is not None and not a.stable and not a.learning.converges and a.feedback_stable:
        headline = "a STABLE feedback loop whose learning does NOT converge"
    lines = [f"{a.preset}: the model predicts {headline}",
             f"  phase margin {num(a.phase_margin_deg, 'deg', '.1f')} at {num(a.gain_crossover_rad_s, 'rad/s')}, "
             f"gain margin {num(a.gain_margin_db, 'dB', '.1f')} at {num(a.phase_crossover_rad_s, 'rad/s')}",
             f"  sensitivity peak Ms {num(a.sensitivity_peak, '', '.2f')} at {num(a.sensitivity_peak_rad_s, 'rad/s')}",
             f"  bandwidth of {a.output} {num(a.bandwidth_rad_s, 'rad/s')}"]
    if a.note:  # which loop the margins are of, where the controller has more than one input
        lines.insert(1, f"  ({a.note})")
    if a.flexible_mode is not None:
        lines.append(f"  flexible mode {a.flexible_mode[0]:.4g} rad/s, damping {a.flexible_mode[1]:.3g}")
    lines.extend(_kind_lines(a.kind_figures))
    if len(a.step):  # every covered loop has integral action: the step settles at 1 per unit
        final, over = float(a.step[-1]), 100.0 * (float(np.max(a.step)) - 1.0)
        settled = "settled" if abs(final - 1.0) < 0.02 else f"not settled yet ({final:.3g} per unit)"
        lines.append(f"  reference step of {a.output}: overshoot {max(over, 0.0):.1f} %, after "
                     f"{a.step_time_s[-1]:g} s {settled}")
    if a.largest_linear_step is not None:
        unit = "rad/s" if a.output.endswith("_rad_s") else "rad"
        lines.append(f"  the torque limit clamps reference steps above {a.largest_linear_step:.3g} {unit}: "
                     "the linear step is then not what runs")
    lines.append("  closed-loop modes (rad/s, damping): "
                 + ", ".join(f"{w:.4g}/{z:.3f}" for w, z in a.modes if w < 3000.0))
    if a.learning is not None:
        lines += analysis_learning.format_convergence(a.learning)
    return "\n".join(lines)


def _kind_lines(figures: tuple[tuple[str, str, float | None, str], ...]) -> list[str]:
    """A kind's own figures, one line per figure; words that begin with two spaces go on
    with the line before ("  at" with a space, others after a comma)."""
    lines: list[str] = []
    for _key, words, value, unit in figures:
        text = f"{words.strip()} {'-' if value is None else f'{value:.4g} {unit}'.rstrip()}"
        if words.startswith("  ") and lines and len(lines[-1]) + len(text) < 96:
            lines[-1] += (" " if words.strip().startswith("at") else ", ") + text
        elif words.startswith("  ") and lines:
            lines.append(f"    {text}")
        else:
            lines.append(f"  {text}")
    return lines

