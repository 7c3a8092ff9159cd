"""State feedback with an observer on the motor encoder only: LQR or pole placement,
a steady-state Kalman filter (the observer of LQG), integral action on the velocity error,
and a disturbance observer (paper, section 4.2).

Design model (build time): the simulator's exact discretisation (ZOH, current-loop lag,
fractional network delay), reduced to the states that the motor command moves and the
motor encoder sees,

    x = [phi_m, th, w_m, w_l, tau_m, u_old, d_l]  th = phi_m - phi_l (twist), u_old the
                                                 command still in flight (the delay), d_l a
                                                 constant load torque (the observer's
                                                 disturbance state: no bias under a load step)
    x[k+1] = A x[k] + B u[k],  y[k] = phi_m[k] = C x[k]

Controller state xc = [th, w_m - r, w_l - r, tau_m, u_old, z], z[k+1] = z[k] + dt (w_m - r):
u = -K xc (the rigid position is left free: this is a velocity loop). K from LQR
(scipy's discrete Riccati solver) or from pole placement (scipy.signal.place_poles).

Observer, predictor-corrector (current estimator):
    x^[k|k]   = x^[k|k-1] + L (y[k] - C x^[k|k-1])
    x^[k+1|k] = A x^[k|k] + B u[k]
with L the steady-state Kalman gain for process noise Qn on the torque and measurement
noise Rn (the encoder's quantization as white noise of variance q^2/12), so the estimate
error obeys e[k+1] = (A - A L C) e[k].

Per cycle: runtime.blocks.statefeedback.ObserverStateFeedback (observer_state_feedback).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.signal import place_poles

from runtime.blocks.statefeedback import N, STATES, ObserverStateFeedback
from runtime.config.load import Experiment
from runtime.config.schema import PlantParams
from runtime.design.discretisation import discretise
from runtime.design.models import design_plant


@dataclass(frozen=True)
class DesignModel:
    a: np.ndarray  # (7, 7)
    b: np.ndarray  # (7, 1)
    c: np.ndarray  # (1, 7): the motor encoder
    dt_s: float


def design_model(plant: PlantParams, dt_s: float) -> DesignModel:
    """The reduced exact model; needs a current-loop lag and less than a period of delay."""
    m = discretise(plant, dt_s)
    if m.whole_delay_periods != 0 or "tm" not in m.states:
        raise ValueError("state feedback needs a current-loop lag and a network delay below one period")
    pick = [m.states.index(s) for s in STATES[:5]]
    a = np.zeros((N, N))
    a[:5, :5] = m.phi[np.ix_(pick, pick)]
    a[:5, 5] = m.gamma_old[pick, 0]
    a[:5, 6] = m.gamma_extra[pick, 1]  # the load torque acts on the load mass, held over the period
    a[6, 6] = 1.0  # constant (a random walk for the Kalman filter)
    b = np.zeros((N, 1))
    b[:5, 0] = m.gamma_new[pick, 0]
    b[5, 0] = 1.0
    c = np.zeros((1, N))
    c[0, 0] = 1.0
    return DesignModel(a, b, c, dt_s)


def regulator_model(model: DesignModel) -> tuple[np.ndarray, np.ndarray]:
    """(Ac, Bc) of xc = [th, wm, wl, tm, u_old, z]: the position and the load torque (not
    controllable) dropped, the integrator added."""
    keep = [1, 2, 3, 4, 5]
    ac = np.zeros((6, 6))
    ac[:5, :5] = model.a[np.ix_(keep, keep)]
    ac[5, 1] = model.dt_s  # z += dt * (w_m - r)
    ac[5, 5] = 1.0
    bc = np.zeros((6, 1))
    bc[:5, 0] = model.b[keep, 0]
    return ac, bc


def lqr_gain(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: float) -> np.ndarray:
    """K minimising sum x'Qx + r u^2 for x[k+1] = A x + B u: K = (r + B'PB)^-1 B'PA."""
    p = solve_discrete_are(a, b, q, np.array([[r]]))
    return np.linalg.solve(np.array([[r]]) + b.T @ p @ b, b.T @ p @ a)


def place_gain(a: np.ndarray, b: np.ndarray, poles_z: list[complex]) -> np.ndarray:
    """K with eig(A - B K) = poles_z (discrete poles)."""
    return np.atleast_2d(place_poles(a, b, poles_z).gain_matrix)


def kalman_gain(model: DesignModel, torque_noise_nm: float, measurement_noise_rad: float,
                load_torque_noise_nm: float = 0.0) -> np.ndarray:
    """Steady-state current-estimator gain L (7, 1): white torque noise on the motor torque
    state, a random walk of the load torque state (load_torque_noise_nm per period), white
    measurement noise on the encoder; the a-priori covariance P solves the DARE."""
    g = np.zeros((N, 2))
    g[4, 0] = 1.0  # motor-side disturbance enters where the torque does
    g[6, 1] = 1.0  # the load torque wanders
    qn = g @ np.diag([torque_noise_nm**2, load_torque_noise_nm**2]) @ g.T + np.eye(N) * 1e-14
    rn = np.array([[measurement_noise_rad**2]])
    p = solve_discrete_are(model.a.T, model.c.T, qn, rn)
    return p @ model.c.T @ np.linalg.inv(model.c @ p @ model.c.T + rn)


def closed_loop_poles(model: DesignModel, k: np.ndarray, l: np.ndarray) -> np.ndarray:
    """Regulator poles eig(Ac - Bc K) and estimator poles eig(A - A L C) (separation)."""
    ac, bc = regulator_model(model)
    return np.concatenate([np.linalg.eigvals(ac - bc @ k), np.linalg.eigvals(model.a - model.a @ l @ model.c)])


def damping_of(poles_z: np.ndarray, dt_s: float, band_rad_s: tuple[float, float] = (40.0, 2000.0)) -> list[tuple[float, float]]:
    """(w_n [rad/s], damping) of the oscillatory poles in the band."""
    out = []
    for z in poles_z:
        if z.imag <= 1e-9 or abs(z) < 1e-12:
            continue
        s = np.log(z) / dt_s
        if band_rad_s[0] <= abs(s) <= band_rad_s[1]:
            out.append((float(abs(s)), float(-s.real / abs(s))))
    return sorted(out)


def observer_state_feedback(model: DesignModel, k: np.ndarray, l: np.ndarray, limit_nm: float) -> ObserverStateFeedback:
    """The per-cycle controller of this design (runtime.blocks.statefeedback)."""
    return ObserverStateFeedback(model.a, model.b, k, l, model.dt_s, limit_nm)


def discrete_poles(poles: list, dt_s: float) -> list[complex]:
    """z = exp(s dt) of PoleSpec-like items (frequency_hz, damping): a pair for damping < 1,
    one real pole at -w otherwise. Raises ValueError unless they make six poles."""
    out: list[complex] = []
    for p in poles:
        w = 2.0 * math.pi * p.frequency_hz
        if p.damping < 1.0:
            s = complex(-p.damping * w, w * math.sqrt(1.0 - p.damping * p.damping))
            out += [complex(np.exp(s * dt_s)), complex(np.exp(s.conjugate() * dt_s))]
        else:
            out.append(complex(math.exp(-w * dt_s)))
    if len(out) != N - 1:
        raise ValueError(f"pole placement needs {N - 1} regulator poles (pairs count two), got {len(out)}")
    return out


def design_state_feedback(experiment: Experiment) -> tuple[DesignModel, np.ndarray, np.ndarray]:
    """(model, K, L) of the preset's LQR + Kalman design."""
    spec, rig = experiment.preset.state_feedback, experiment.rig
    plant = design_plant(spec.model, rig, experiment.preset_path)
    model = design_model(plant, rig.period_s)
    ac, bc = regulator_model(model)
    if spec.type == "poles":
        k = place_gain(ac, bc, discrete_poles(spec.poles, rig.period_s))
    else:
        q = np.diag([spec.q_twist, spec.q_velocity, spec.q_velocity, 0.0, 0.0, spec.q_integral])
        k = lqr_gain(ac, bc, q, spec.r_torque)
    l = kalman_gain(model, spec.torque_noise_nm, spec.measurement_noise_rad, spec.load_torque_noise_nm)
    if spec.observer == "reduced":  # (6, 1): the reduced-order observer's gain instead
        from runtime.design.reducedobserver import reduced_gain  # it imports this module

        l = reduced_gain(model, spec.torque_noise_nm, spec.measurement_noise_rad, spec.load_torque_noise_nm)
    return model, k, l
