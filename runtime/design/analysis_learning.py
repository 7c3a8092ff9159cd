"""The learning controllers on the loop model (issue 14): repetitive control (lab 11) and
iterative learning control (lab 12), their convergence condition beside the feedback loop
underneath (runtime.design.analysis: the PI or cascade the learning is added to).

Repetitive control adds its torque v at the plant input, after the PI's filters
(runtime.stages.CourseStages.control), and learns from the motor velocity error e = r - w
the block sees (the drive's velocity or the motor encoder's difference). T_rc(z) is the loop
model's response from v to that velocity with the PI closed, so e = e_d - T_rc v.

    plug_in    v = z^-N Q(z) (v + kr z^lead e), Q = (z + 2 + 1/z) / 4 (the block's FIR):
               the error of the learnt part contracts by Q (1 - kr z^lead T_rc) each period,
               so the plug-in condition max_w |Q(e^{jw dt}) (1 - kr e^{jw lead dt} T_rc)| < 1
               guarantees convergence; where it exceeds 1 the period's harmonics there grow
               by that factor per period (with N = 1000 they lie every 6.3 rad/s: it is
               necessary too, and the run diverges, slowly when the excess is small). At the k-th
               harmonic of the period (z^N = 1) the steady error is e_d (1 - Q)/(1 - Q (1 - kr z^lead T_rc)).
    harmonic   every order h is the exact LTI internal model (from the block's update, u[k]
               from the errors before k): C_h(z) = g (Re(a e^{jW}) z - Re(a)) / (z^2 - 2 cos W z + 1),
               W = h w0 dt, a = 1/S_h the inverse of the design model's response. The loop
               closed with the PI and every C_h is LTI: it converges iff its poles lie inside
               the unit circle; the pole pair at each harmonic gives the error's time constant
               there, and in steady state the harmonic is rejected completely (C_h has a pole on it).

ILC adds u_j to the cascade's position reference during trial j and learns between trials,
u_{j+1} = Q (u_j + L e_j), e_j = e_0 - G u_j: G the lifted (lower-triangular Toeplitz) matrix
of the loop model's exact impulse response from the correction to the motor position, L and
Q the matrices the chain's own learner applies (runtime.blocks.ilc step_matrix, filter_matrix).
The correction converges iff the spectral radius of M = Q (I - L G) is below 1 (asymptotic),
monotonically in the 2-norm if ||M|| < 1, both on the corrections the learning can reach
(the range of Q L: a basis-function law's basis, the directions G sees). The predicted error of every trial is that map run
from the first trial's predicted error (each trial from rest: the run's rest between trials
is runtime.design.predicted_learning's business).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import control
import numpy as np

from runtime.config.load import Experiment
from runtime.config.schema import PlantParams
from runtime.design import loopmodel
from runtime.design.learning_blocks import build_ilc, without_learning

_Q_FIR = (0.25, 0.5, 0.25)  # runtime.blocks.repetitive._Q: taps at z^-1, 1, z


@dataclass(frozen=True)
class Convergence:
    """The learning filter's convergence condition on the loop model. `value` is the
    condition's left side (below 1: it holds), found at `at_rad_s` where it has one."""

    law: str
    condition: str
    value: float
    converges: bool
    verdict: str  # "converges", "monotone", "asymptotic", "not guaranteed", "not convergent"
    at_rad_s: float | None = None
    norm: float | None = None  # ILC: ||Q (I - L G)||_2
    contraction_per_trial: float | None = None  # ILC: predicted RMS of trial 1 over trial 0
    predicted_trial_rms: tuple[float, ...] = ()  # ILC: every trial, from rest, error units
    harmonics: tuple[dict, ...] = ()  # RC: per order of the period

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def with_learning(base, experiment: Experiment, plant: PlantParams | None):  # noqa: ANN001, ANN201
    """The feedback loop's analysis `base` (runtime.design.analysis.analyze of
    `without_learning(experiment)`) with the learning filter's convergence condition; the
    loop counts as stable only if the feedback is stable and the learning converges."""
    if not base.covered:
        return replace(base, preset=experiment.preset.name)
    plant = plant or experiment.rig.plant
    if experiment.preset.repetitive is not None:
        learning = repetitive_convergence(experiment, plant, base.omega_rad_s)
    else:
        learning = ilc_convergence(experiment, plant)
    return replace(base, preset=experiment.preset.name, stable=base.stable and learning.converges, learning=learning,
                   feedback_stable=base.stable)


# ------------------------------------------------------------------ repetitive control


def rc_velocity_response(plant: PlantParams, spec: loopmodel.LoopSpec, dt_s: float, omega_rad_s: np.ndarray) -> np.ndarray:
    """T_rc(e^{jw dt}): from the RC's torque (added at the plant input) to the motor velocity
    its error uses, the feedback loop closed."""
    closed = control.feedback(loopmodel.plant_ss(plant, dt_s), loopmodel.controller_ss(spec, dt_s), sign=+1)
    z = np.exp(1j * np.maximum(omega_rad_s, 1e-3) * dt_s)
    response = np.asarray(closed(z)).reshape(4, -1)
    if spec.encoder_cutoff_hz is None:
        return response[1]
    a = loopmodel.lowpass1_alpha(spec.encoder_cutoff_hz, dt_s)
    return response[0] * a * (z - 1.0) / (dt_s * (z - (1.0 - a)))


def q_fir(omega_rad_s: np.ndarray, dt_s: float) -> np.ndarray:
    """The plug-in RC's zero-phase Q at e^{jw dt}: 1/2 + 1/2 cos(w dt)."""
    return _Q_FIR[1] + 2.0 * _Q_FIR[0] * np.cos(omega_rad_s * dt_s)


def repetitive_convergence(experiment: Experiment, plant: PlantParams, omega_rad_s: np.ndarray) -> Convergence:
    spec, dt = experiment.preset.repetitive, experiment.rig.period_s
    loop = loopmodel.loop_spec(without_learning(experiment).preset, dt)
    if spec.type == "plug_in":
        return _plug_in(spec, loop, plant, dt, omega_rad_s)
    return _harmonic(experiment, loop, plant, dt)


def _plug_in(spec, loop: loopmodel.LoopSpec, plant: PlantParams, dt: float, omega: np.ndarray) -> Convergence:
    def contraction(w: np.ndarray) -> np.ndarray:
        t_rc = rc_velocity_response(plant, loop, dt, w)
        return q_fir(w, dt) * (1.0 - spec.gain * np.exp(1j * w * spec.lead_samples * dt) * t_rc)

    value = np.abs(contraction(omega))
    worst = int(np.argmax(value))
    w0 = 2.0 * math.pi / spec.period_s
    orders = np.array(sorted(set(spec.orders) | {1}), dtype=float)
    at_harmonics = contraction(orders * w0)
    q = q_fir(orders * w0, dt)
    harmonics = tuple({"order": int(h), "frequency_rad_s": float(h * w0), "per_period": float(abs(c)),
                       "steady_attenuation": float(abs((1.0 - qh) / (1.0 - c)))}
                      for h, c, qh in zip(orders, at_harmonics, q))
    # every w0-spaced harmonic of the period is multiplied by the contraction each period: with a
    # period of many samples the harmonics lie densely, so above 1 anywhere some of them grow
    ok = bool(value[worst] < 1.0)
    return Convergence("plug-in repetitive", "max |Q (1 - kr z^lead T_rc)| < 1", float(value[worst]), ok,
                       "converges" if ok else "not convergent", float(omega[worst]), harmonics=harmonics)


def harmonic_filter(orders: list[int], w0_rad_s: float, responses: np.ndarray, gain: float,
                    dt_s: float) -> control.TransferFunction:
    """C(z), error -> torque, of runtime.blocks.repetitive.HarmonicCanceller (module docstring)."""
    total = control.tf([0.0], [1.0], dt_s)
    for h, s in zip(orders, responses):
        a, w = 1.0 / complex(s), h * w0_rad_s * dt_s
        num = [gain * (a * complex(math.cos(w), math.sin(w))).real, -gain * a.real]
        total = total + control.tf(num, [1.0, -2.0 * math.cos(w), 1.0], dt_s)
    return total


def _harmonic(experiment: Experiment, loop: loopmodel.LoopSpec, plant: PlantParams, dt: float) -> Convergence:
    spec = experiment.preset.repetitive
    w0 = 2.0 * math.pi / spec.period_s
    c = harmonic_filter(spec.orders, w0, loopmodel.harmonic_responses(experiment, w0), spec.gain, dt)
    poles = _poles_with_rc(plant, loop, c, dt)
    moving = poles[np.abs(poles - 1.0) > 1e-9]
    worst = moving[int(np.argmax(np.abs(moving)))]
    n = int(round(spec.period_s / dt))
    harmonics = []
    for h in spec.orders:
        near = moving[int(np.argmin(np.abs(moving - np.exp(1j * h * w0 * dt))))]
        r = float(abs(near))
        harmonics.append({"order": int(h), "frequency_rad_s": float(h * w0), "pole_modulus": r,
                          "time_constant_s": (-dt / math.log(r)) if 0.0 < r < 1.0 else None,
                          "per_period": r ** n, "steady_attenuation": 0.0})
    ok = bool(abs(worst) < 1.0 - 1e-12)
    return Convergence("harmonic repetitive", "every pole of the loop with the RC inside |z| < 1",
                       float(abs(worst)), ok, "converges" if ok else "not convergent",
                       float(abs(np.angle(worst)) / dt), harmonics=tuple(harmonics))


def _poles_with_rc(plant: PlantParams, loop: loopmodel.LoopSpec, c: control.TransferFunction, dt: float) -> np.ndarray:
    """Poles of the plant under the PI plus the RC filter c acting on -(the RC's velocity)."""
    z = control.tf([1.0, 0.0], [1.0], dt)
    if loop.encoder_cutoff_hz is None:
        path = {1: -c}
    else:
        a = loopmodel.lowpass1_alpha(loop.encoder_cutoff_hz, dt)
        path = {0: -c * (a * (z - 1.0) / (dt * (z - (1.0 - a))))}
    k = control.parallel(loopmodel.controller_ss(loop, dt), loopmodel._row(path, dt))  # noqa: SLF001
    closed = control.feedback(loopmodel.plant_ss(plant, dt), k, sign=+1)
    return np.linalg.eigvals(np.asarray(closed.A))


# ------------------------------------------------------------ iterative learning control


def correction_impulse(plant: PlantParams, loop: loopmodel.LoopSpec, dt: float, samples: int) -> np.ndarray:
    """h[0..samples): the motor position's response to a unit correction at sample 0."""
    u = np.zeros(samples)
    u[0] = 1.0
    sys = loopmodel.correction_system(plant, loop, dt)
    return np.asarray(control.forced_response(sys, T=np.arange(samples) * dt, U=u).outputs)[0]


def ilc_convergence(experiment: Experiment, plant: PlantParams) -> Convergence:
    from runtime.design.ilc_lifted import lifted_matrix
    from runtime.design.predicted_learning import first_trial_error

    spec, dt = experiment.preset.ilc, experiment.rig.period_s
    learner = build_ilc(experiment)  # the chain's own law, designed on its own model
    n = learner.samples
    loop = loopmodel.loop_spec(without_learning(experiment).preset, dt)
    g = lifted_matrix(correction_impulse(plant, loop, dt, n), n)
    l_matrix, q_matrix = learner.step_matrix(), learner.filter_matrix()
    m = q_matrix @ (np.eye(n) - l_matrix @ g)
    rho, norm = learnable_radius_and_norm(m, q_matrix @ l_matrix)
    rms = trial_errors(first_trial_error(experiment, plant), g, l_matrix, q_matrix, spec.trials)
    verdict = "monotone" if norm < 1.0 else "asymptotic" if rho < 1.0 else "not convergent"
    return Convergence(f"ILC {spec.type}", "spectral radius of Q (I - L G) < 1 (monotone if ||Q (I - L G)|| < 1)",
                       rho, rho < 1.0, verdict, None, norm, rms[1] / rms[0] if rms[0] > 0 else None, tuple(rms))


def learnable_radius_and_norm(m: np.ndarray, reach: np.ndarray, tol: float = 1e-9) -> tuple[float, float]:
    """(spectral radius, 2-norm) of the trial map M on the corrections the learning can
    reach, the range of Q L (from u_0 = 0 every correction lies there): a basis-function
    law moves only its basis' directions, a norm-optimal one only those G sees (the trial's
    last samples act after it ends); the rest stay zero, with eigenvalue 1 and no effect."""
    u, s, _ = np.linalg.svd(reach)
    basis = u[:, s > tol * s[0]]
    reduced = basis.T @ m @ basis
    return float(np.max(np.abs(np.linalg.eigvals(reduced)))), float(np.linalg.norm(reduced, 2))


def trial_errors(e0: np.ndarray, g: np.ndarray, l_matrix: np.ndarray, q_matrix: np.ndarray, trials: int) -> list[float]:
    """RMS error of every trial from rest: u_{j+1} = Q (u_j + L e_j), e_j = e0 - G u_j."""
    u = np.zeros(len(e0))
    out = []
    for _ in range(trials):
        e = e0 - g @ u
        out.append(float(np.sqrt(np.mean(e * e))))
        u = q_matrix @ (u + l_matrix @ e)
    return out


def format_convergence(c: Convergence) -> list[str]:
    """The lines format_analysis adds for a learning controller."""
    lines = [f"  learning ({c.law}): {c.condition}: {c.value:.6g}"
             + ("" if c.at_rad_s is None else f" at {c.at_rad_s:.4g} rad/s") + f" -> {c.verdict.upper()}"]
    if c.norm is not None:
        lines.append(f"  ||Q (I - L G)||_2 {c.norm:.4g}; predicted error contraction trial 1 / trial 0 "
                     + ("-" if c.contraction_per_trial is None else f"{c.contraction_per_trial:.3g}"))
        lines.append("  predicted trial error RMS (from rest): " + ", ".join(f"{r:.3g}" for r in c.predicted_trial_rms))
    for h in c.harmonics:
        tau = h.get("time_constant_s")
        lines.append(f"  harmonic {h['order']} ({h['frequency_rad_s']:.4g} rad/s): per period x{h['per_period']:.3g}, "
                     f"steady error x{h['steady_attenuation']:.3g}" + ("" if tau is None else f", time constant {tau:.3g} s"))
    return lines
