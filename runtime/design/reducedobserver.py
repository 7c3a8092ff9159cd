"""Reduced-order observer for the state feedback of runtime.design.statefeedback: the motor
position is measured and used as it is, only the six other states are estimated (paper,
section 4.2: full and reduced-order observers).

Partition of the design model, x = [y; x2], y = phi_m, x2 = [th, w_m, w_l, tau_m, u_old, d_l]:

    y[k+1]  = A11 y[k] + A12 x2[k] + B1 u[k]
    x2[k+1] = A21 y[k] + A22 x2[k] + B2 u[k]

The first row is a measurement of A12 x2[k]: m[k] = y[k+1] - A11 y[k] - B1 u[k]. Observer
(Luenberger's reduced order, in z = x2^ - Lr y so that y[k+1] is never needed early):

    x2^[k]  = z[k] + Lr y[k]
    z[k+1]  = (A22 - Lr A12) x2^[k] + (A21 - Lr A11) y[k] + (B2 - Lr B1) u[k]

so the estimate error obeys e2[k+1] = (A22 - Lr A12) e2[k]. Lr is the steady-state Kalman
predictor gain of the pair (A22, A12) with the same noise model as the full observer.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are

from runtime.design.statefeedback import N, DesignModel, regulator_model


def partition(model: DesignModel) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
    """(A11, A12 (1, 6), A21 (6, 1), A22 (6, 6), B1, B2 (6, 1)) with y = phi_m first."""
    a, b = model.a, model.b
    return float(a[0, 0]), a[:1, 1:], a[1:, :1], a[1:, 1:], float(b[0, 0]), b[1:, :]


def reduced_gain(model: DesignModel, torque_noise_nm: float, measurement_noise_rad: float,
                 load_torque_noise_nm: float = 0.0) -> np.ndarray:
    """Lr (6, 1): the Kalman predictor gain A22 P A12' (A12 P A12' + R)^-1 of the reduced
    pair, P from the DARE; R is the noise of m[k], two encoder readings' worth."""
    _, a12, _, a22, _, _ = partition(model)
    g = np.zeros((N - 1, 2))
    g[3, 0] = 1.0  # the motor torque state, as in kalman_gain
    g[5, 1] = 1.0  # the load torque's random walk
    qn = g @ np.diag([torque_noise_nm**2, load_torque_noise_nm**2]) @ g.T + np.eye(N - 1) * 1e-14
    rn = np.array([[2.0 * measurement_noise_rad**2]])  # m[k] holds y[k+1] and y[k]
    p = solve_discrete_are(a22.T, a12.T, qn, rn)
    return a22 @ p @ a12.T @ np.linalg.inv(a12 @ p @ a12.T + rn)


def reduced_estimator_poles(model: DesignModel, lr: np.ndarray) -> np.ndarray:
    """eig(A22 - Lr A12): the estimate error's poles."""
    _, a12, _, a22, _, _ = partition(model)
    return np.linalg.eigvals(a22 - lr @ a12)


def reduced_closed_loop_poles(model: DesignModel, k: np.ndarray, lr: np.ndarray) -> np.ndarray:
    """Regulator poles eig(Ac - Bc K) and the reduced observer's (separation)."""
    ac, bc = regulator_model(model)
    return np.concatenate([np.linalg.eigvals(ac - bc @ k), reduced_estimator_poles(model, lr)])


def _rows(m: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(v) for v in row) for row in np.atleast_2d(m))


class ReducedObserverStateFeedback:
    """u = -K [th^, w_m^ - r, w_l^ - r, tau_m^, u_old^, z_int], the states from the reduced
    observer; the same interface as ObserverStateFeedback (`estimate` in STATES order,
    phi_m the measurement itself)."""

    __slots__ = ("dt_s", "limit", "_f", "_gy", "_gu", "_lr", "_k", "_z", "_x2", "_next", "_int",
                 "output", "estimate", "integral_term")

    def __init__(self, model: DesignModel, k: np.ndarray, lr: np.ndarray, limit_nm: float) -> None:
        a11, a12, a21, a22, b1, b2 = partition(model)
        self.dt_s = model.dt_s
        self.limit = limit_nm
        self._f = _rows(a22 - lr @ a12)
        self._gy = tuple(float(v) for v in (a21 - lr * a11)[:, 0])
        self._gu = tuple(float(v) for v in (b2 - lr * b1)[:, 0])
        self._lr = tuple(float(v) for v in lr[:, 0])
        self._k = tuple(float(v) for v in np.asarray(k).ravel())
        self.reset(0.0)

    def reset(self, position_rad: float) -> None:
        """At rest at the measured position: x2^ = 0, so z = -Lr y; integrator empty."""
        self._z = [-g * position_rad for g in self._lr]
        self._x2 = [0.0] * (N - 1)
        self._next = [0.0] * (N - 1)
        self._int = 0.0
        self.output = self.integral_term = 0.0
        self.estimate = (position_rad,) + tuple(self._x2)

    def update(self, velocity_ref: float, position_meas: float) -> float:
        """Torque command [N*m] from the motor position [rad] and the velocity reference [rad/s]."""
        x2, z, lr = self._x2, self._z, self._lr
        for i in range(N - 1):
            x2[i] = z[i] + lr[i] * position_meas
        th, wm, wl, tm, u_old = x2[0], x2[1], x2[2], x2[3], x2[4]
        k, integ = self._k, self._int
        self.integral_term = -k[5] * integ
        u = -(k[0] * th + k[1] * (wm - velocity_ref) + k[2] * (wl - velocity_ref) + k[3] * tm + k[4] * u_old + k[5] * integ)
        limit = self.limit
        if u > limit or u < -limit:
            u = limit if u > 0 else -limit  # the integrator holds while clamped (anti-windup)
        else:
            self._int = integ + self.dt_s * (wm - velocity_ref)
        f, gy, gu, nxt = self._f, self._gy, self._gu, self._next
        for i in range(N - 1):
            row = f[i]
            acc = gy[i] * position_meas + gu[i] * u
            for j in range(N - 1):
                acc += row[j] * x2[j]
            nxt[i] = acc
        self._z, self._next = nxt, z  # swap the two preallocated lists
        self.estimate = (position_meas, th, wm, wl, tm, u_old, x2[5])
        self.output = u
        return u
