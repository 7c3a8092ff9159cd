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

from runtime.blocks.reducedobserver import ReducedObserverStateFeedback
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


def reduced_observer_state_feedback(model: DesignModel, k: np.ndarray, lr: np.ndarray,
                                    limit_nm: float) -> ReducedObserverStateFeedback:
    """The per-cycle controller of this design: the observer's matrices of the module
    docstring, z[k+1] = F x2^ + Gy y + Gu u (runtime.blocks.reducedobserver)."""
    a11, a12, a21, a22, b1, b2 = partition(model)
    return ReducedObserverStateFeedback(a22 - lr @ a12, a21 - lr * a11, b2 - lr * b1, lr, k, model.dt_s, limit_nm)
