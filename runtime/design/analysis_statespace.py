"""Loop analysis and predicted signals of the state-space velocity controllers: state feedback
with a full or reduced-order observer (runtime.design.statefeedback, reducedobserver; lab 8)
and the H-infinity / H2 controller (runtime.design.robust; lab 8b), issue 14.

Each controller is written exactly as its block computes it per cycle, as one discrete
system from (r, pm, wm, pl, wl) to the torque command u (the reference enters through the
controller's own path, so that the observer's and the synthesis' states are shared):

  state feedback, full observer (runtime.blocks.statefeedback), states x^[k|k-1] and z:
      xc = M x^ + L y, M = I - L C        (the corrector, y = phi_m)
      u  = -Kx xc - kz z + (K_wm + K_wl) r (Kx: K on [th, w_m, w_l, tau_m, u_old] of xc)
      x^+ = A xc + B u,  z+ = z + dt (w_m^ - r)
  reduced observer (runtime.blocks.reducedobserver): x2^ = zr + Lr y, the same u on x2^,
      zr+ = F x2^ + Gy y + Gu u
  H-infinity / H2 (runtime.blocks.statespace, runtime.stages.RobustLoop): u = K(z) (r - v),
      K the Tustin discretisation the loop runs, v the fed-back velocity as the chain
      measures it (drive or encoder difference of the fed-back side, measurement filter).

then the control-action filter of the preset after it (runtime.stages.CourseStages.control).
Unclamped, the anti-windup corrections of both blocks are exactly zero, so this is their
linear model; the torque limit (and the clamp's conditioning) is what it leaves out. The
plant is runtime.design.predicted.plant2_ss (the simulator's exact discretisation, both
torque inputs). The loop is broken at the plant input, L = -K_y P, for the margins and Ms.

For state feedback on its own design plant the closed loop's poles are the design's
(separation principle): eig(Ac - Bc K) and the observer's, plus the plant's states the
design leaves out (the two rigid positions at z = 1, the load-side current lag and command
in flight, untouched by the motor command).
"""

from __future__ import annotations

import math

import control
import numpy as np

from runtime.blocks.filters import lowpass1_alpha
from runtime.config.load import Experiment
from runtime.config.schema import PlantParams
from runtime.design import loopmodel
from runtime.design.analysis_result import LoopAnalysis, margins
from runtime.design import twoinput
from runtime.design.predicted import Prediction, signal_channels, plant2_ss, prediction_plant, run_inputs

def kind_words(experiment: Experiment) -> str:
    """The controller this module models for the preset, in words."""
    preset = experiment.preset
    if preset.robust is not None:  # runtime.experiment: the robust controller replaces the others
        return f"the {'H-infinity' if preset.robust.type == 'hinf' else 'H2'} controller"
    observer = "reduced-order observer" if preset.state_feedback.observer == "reduced" else "Kalman observer"
    return f"state feedback ({preset.state_feedback.type}) with a {observer}"


def not_modelled_reason(experiment: Experiment) -> str | None:
    """Why this module does not model the preset's loop (another controller beside it, a
    kind other than velocity), or None."""
    return twoinput.combination_reason(experiment, ("state_feedback", "robust"), kind_words(experiment))


def controller(experiment: Experiment) -> control.StateSpace:
    """(r, pm, wm, pl, wl) -> motor torque command, as the chain computes it (module docstring)."""
    preset, dt = experiment.preset, experiment.rig.period_s
    if preset.robust is not None:
        law = _robust(experiment)
    else:
        law = _state_feedback(experiment)
    control_filter = loopmodel.filter_tf(loopmodel.loop_spec(preset, dt).control_filter, dt)
    return control.series(law, control.ss(control_filter))


def _state_feedback(experiment: Experiment) -> control.StateSpace:
    from runtime.design.statefeedback import design_state_feedback

    model, k, l = design_state_feedback(experiment)
    if l.shape[0] == model.a.shape[0]:
        return full_observer_controller(model, k, l)
    return reduced_observer_controller(model, k, l)


def _gains(k: np.ndarray) -> tuple[np.ndarray, float, float]:
    """(K on [th, w_m, w_l, tau_m, u_old], the integrator's gain, the reference's gain)."""
    k = np.asarray(k, dtype=float).ravel()
    return k[:5], float(k[5]), float(k[1] + k[2])  # u = -K [th, wm - r, wl - r, tm, u_old, z]


def full_observer_controller(model: object, k: np.ndarray, l: np.ndarray) -> control.StateSpace:
    """runtime.blocks.statefeedback.ObserverStateFeedback as a system, states [x^[k|k-1], z]."""
    a, b, c, dt = model.a, model.b, model.c, model.dt_s
    n = a.shape[0]
    ks, kz, kr = _gains(k)
    kx = np.zeros((1, n))
    kx[0, 1:6] = ks  # x = [pm, th, wm, wl, tm, u_old, d_l]
    m = np.eye(n) - l @ c
    closed = a - b @ kx
    e_wm = np.zeros((1, n))
    e_wm[0, 2] = 1.0
    big_a = np.block([[closed @ m, -b * kz], [dt * e_wm @ m, np.ones((1, 1))]])
    big_b = np.block([[b * kr, closed @ l], [-dt * np.ones((1, 1)), dt * e_wm @ l]])  # inputs (r, y)
    big_c = np.hstack([-kx @ m, [[-kz]]])
    big_d = np.array([[kr, (-kx @ l).item()]])
    return _on_outputs(control.ss(big_a, big_b, big_c, big_d, dt), measured=0)


def reduced_observer_controller(model: object, k: np.ndarray, lr: np.ndarray) -> control.StateSpace:
    """runtime.blocks.reducedobserver.ReducedObserverStateFeedback as a system, states [zr, z]
    (x2^ = zr + Lr y, x2 = [th, w_m, w_l, tau_m, u_old, d_l])."""
    from runtime.design.reducedobserver import partition

    a11, a12, a21, a22, b1, b2 = partition(model)
    f, gy, gu, dt = a22 - lr @ a12, a21 - lr * a11, b2 - lr * b1, model.dt_s
    n = f.shape[0]
    ks, kz, kr = _gains(k)
    kx = np.zeros((1, n))
    kx[0, :5] = ks
    e_wm = np.zeros((1, n))
    e_wm[0, 1] = 1.0
    # u = -Kx (zr + Lr y) - kz z + kr r
    big_a = np.block([[f - gu @ kx, -gu * kz], [dt * e_wm, np.ones((1, 1))]])
    big_b = np.block([[gu * kr, f @ lr + gy - gu @ kx @ lr], [-dt * np.ones((1, 1)), dt * e_wm @ lr]])
    big_c = np.hstack([-kx, [[-kz]]])
    big_d = np.array([[kr, (-kx @ lr).item()]])
    return _on_outputs(control.ss(big_a, big_b, big_c, big_d, dt), measured=0)


def _on_outputs(law: control.StateSpace, measured: int) -> control.StateSpace:
    """A (r, y) -> u system spread onto (r, pm, wm, pl, wl), y being plant output `measured`."""
    b, d = np.asarray(law.B), np.asarray(law.D)
    b5, d5 = np.zeros((b.shape[0], 5)), np.zeros((1, 5))
    b5[:, 0], b5[:, 1 + measured] = b[:, 0], b[:, 1]
    d5[0, 0], d5[0, 1 + measured] = d[0, 0], d[0, 1]
    return control.ss(law.A, b5, law.C, d5, law.dt)


def _robust(experiment: Experiment) -> control.StateSpace:
    """u = K (r - v), K the loop's Tustin controller, v the fed-back velocity's row."""
    from runtime.design.robust import design_robust

    dt = experiment.rig.period_s
    k = design_robust(experiment).discrete
    v = fed_back_velocity_row(loopmodel.loop_spec(experiment.preset, dt), dt)
    va, vb, vc, vd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (v.A, v.B, v.C, v.D))
    error = control.ss(va, np.hstack([np.zeros((va.shape[0], 1)), vb]), -vc, np.hstack([[[1.0]], -vd]), dt)
    return control.series(error, k)


def fed_back_velocity_row(spec: loopmodel.LoopSpec, dt_s: float) -> control.StateSpace:
    """(pm, wm, pl, wl) -> the velocity the chain feeds back (runtime.stages.CourseStages.measure):
    the drive's velocity or the encoder difference of the fed-back side, measurement filter."""
    z = control.tf([1.0, 0.0], [1.0], dt_s)
    measurement = loopmodel.filter_tf(spec.measurement_filter, dt_s)
    p_index, w_index = (0, 1) if spec.feedback_side == "motor" else (2, 3)
    if spec.encoder_cutoff_hz is None:
        return loopmodel._row({w_index: measurement}, dt_s)  # noqa: SLF001 - the loop model's own summing row
    a = lowpass1_alpha(spec.encoder_cutoff_hz, dt_s)
    return loopmodel._row({p_index: measurement * (a * (z - 1.0) / (dt_s * (z - (1.0 - a))))}, dt_s)  # noqa: SLF001


def closed_loop(plant2: control.StateSpace, law: control.StateSpace) -> control.StateSpace:
    """Inputs (r, torque added to the command, load torque), outputs (pm, wm, pl, wl, u):
    the plant's motor command is u = law(r, y) + the added torque."""
    ap, bp, cp = (np.asarray(x, dtype=float) for x in (plant2.A, plant2.B, plant2.C))
    ak, bk, ck, dk = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (law.A, law.B, law.C, law.D))
    b0, b1, bkr, bky, dkr, dky = bp[:, :1], bp[:, 1:], bk[:, :1], bk[:, 1:], dk[:, :1], dk[:, 1:]
    a = np.block([[ap + b0 @ dky @ cp, b0 @ ck], [bky @ cp, ak]])
    b = np.block([[b0 @ dkr, b0, b1], [bkr, np.zeros((ak.shape[0], 2))]])
    c = np.block([[cp, np.zeros((4, ak.shape[0]))], [dky @ cp, ck]])
    d = np.zeros((5, 3))
    d[4, :2] = dkr[0, 0], 1.0
    return control.ss(a, b, c, d, plant2.dt)


def feedback_part(law: control.StateSpace) -> control.StateSpace:
    """K_y: (pm, wm, pl, wl) -> torque command, the controller with the reference at zero."""
    return control.ss(law.A, np.asarray(law.B)[:, 1:], law.C, np.asarray(law.D)[:, 1:], law.dt)


def loop_gain(plant: PlantParams, law: control.StateSpace, dt_s: float, omega_rad_s: np.ndarray) -> np.ndarray:
    """L(e^{jw dt}) = -K_y P, the loop broken at the torque command (negative-feedback sign)."""
    loop = control.series(loopmodel.plant_ss(plant, dt_s), feedback_part(law))
    return -np.asarray(loop(np.exp(1j * omega_rad_s * dt_s))).reshape(-1)


def analyze_state_space(experiment: Experiment, plant: PlantParams | None = None, points: int = 2000,
                        step_s: float = 0.5) -> LoopAnalysis:
    """runtime.design.analysis.analyze for a preset with `state_feedback` or `robust`."""
    reason = not_modelled_reason(experiment)
    if reason is not None:
        return LoopAnalysis(experiment.preset.name, covered=False, note=reason)
    plant = plant or experiment.rig.plant
    dt = experiment.rig.period_s
    law = controller(experiment)
    closed = closed_loop(plant2_ss(plant, dt), law)
    omega = np.geomspace(0.1, 0.999 * math.pi / dt, points)
    loop = loop_gain(plant, law, dt, omega)
    poles = np.linalg.eigvals(np.asarray(closed.A))
    modes = tuple(loopmodel.continuous_modes(poles, dt))
    flexible = [m for m in modes if 40.0 <= m[0] <= 1500.0]
    gm, w_pc, pm, w_gc = margins(loop, omega, lambda w: loop_gain(plant, law, dt, w))
    sensitivity = np.abs(1.0 / (1.0 + loop))
    peak = int(np.argmax(sensitivity))
    out, output = controlled_output(experiment)
    reference = np.asarray(closed[out, 0](np.exp(1j * omega * dt))).reshape(-1)
    t, step, torque_step, torque_peak = _steps(closed, out, dt, step_s)
    bandwidth = loopmodel.bandwidth_rad_s(reference, omega)
    return LoopAnalysis(
        experiment.preset.name, covered=True, note=kind_words(experiment), stable=loopmodel.is_stable(poles),
        gain_margin_db=gm, phase_crossover_rad_s=w_pc, phase_margin_deg=pm, gain_crossover_rad_s=w_gc,
        sensitivity_peak=float(sensitivity[peak]), sensitivity_peak_rad_s=float(omega[peak]), modes=modes,
        flexible_mode=min(flexible, key=lambda m: m[1]) if flexible else None,
        bandwidth_rad_s=bandwidth if math.isfinite(bandwidth) else None, output=output,
        step_time_s=t, step=step, torque_step=torque_step, omega_rad_s=omega, loop_gain=loop,
        largest_linear_step=torque_limit_nm(experiment) / torque_peak if torque_peak > 0.0 else None)


def torque_limit_nm(experiment: Experiment) -> float:
    """The limit the chain clamps the command to (runtime.experiment.ExperimentChain)."""
    rig_limit = experiment.rig.limits.torque_limit_nm
    return min(rig_limit, experiment.preset.safety.torque_limit_nm or rig_limit)


def controlled_output(experiment: Experiment) -> tuple[int, str]:
    """(index in (pm, wm, pl, wl), channel) of the velocity the controller makes follow r:
    the motor's (state feedback integrates w_m^ - r), or the fed-back side's (robust)."""
    load_side = getattr(experiment.preset.controller, "feedback_side", "motor") == "load"
    if experiment.preset.robust is not None and load_side:
        return 3, "load.velocity_rad_s"
    return 1, "motor.velocity_rad_s"


def _steps(closed: control.StateSpace, out: int, dt_s: float, duration_s: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The controlled output's response to a unit reference step and to 1 N*m added to the
    command, and the peak |torque command| of the reference step [N*m per unit]."""
    n = int(round(duration_s / dt_s)) + 1
    t = np.arange(n) * dt_s
    u = np.zeros((3, n))
    u[0] = 1.0
    reference = control.forced_response(closed, T=t, U=u).outputs
    u = np.zeros((3, n))
    u[1] = 1.0
    torque = control.forced_response(closed, T=t, U=u).outputs[out]
    return t, np.asarray(reference[out]), np.asarray(torque), float(np.max(np.abs(reference[4])))


def predict_state_space(experiment: Experiment, cycles: int, origin_rad: tuple[float, float] = (0.0, 0.0),
                        plant: PlantParams | None = None) -> Prediction:
    """runtime.design.analysis.predict_signals for a preset with `state_feedback` or `robust`."""
    reason = not_modelled_reason(experiment)
    if reason is not None:
        return Prediction(why_not=reason)
    plant, model = prediction_plant(experiment, plant)
    dt = experiment.rig.period_s
    t = np.arange(cycles) * dt
    inputs = run_inputs(experiment, t)
    closed = closed_loop(plant2_ss(plant, dt), controller(experiment))
    u = np.vstack([inputs.value, inputs.feedforward_nm, inputs.load_nm])
    response = np.asarray(control.forced_response(closed, T=t, U=u, squeeze=False).outputs)
    spec = loopmodel.loop_spec(experiment.preset, dt)  # the baseline's velocity source: what the chain records
    return Prediction(signal_channels(experiment, spec, t, response[:4], response[4], inputs, origin_rad), model)
