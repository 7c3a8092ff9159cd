"""State feedback with the reduced-order observer, per cycle (the design, F = A22 - Lr A12,
Gy = A21 - Lr A11, Gu = B2 - Lr B1 and Lr, is runtime.design.reducedobserver's):

    x2^[k] = z[k] + Lr y[k],   z[k+1] = F x2^[k] + Gy y[k] + Gu u[k],   y = phi_m
"""

from __future__ import annotations

import numpy as np

from runtime.blocks.statefeedback import N


def _rows(m: np.ndarray) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(v) for v in row) for row in np.atleast_2d(m))


class ReducedObserverStateFeedback:
    """u = -K [th^, w_m^ - r, w_l^ - r, tau_m^, u_old^, z_int], the states from the reduced
    observer; the same interface as ObserverStateFeedback (`estimate` in STATES order,
    phi_m the measurement itself)."""

    __slots__ = ("dt_s", "limit", "_f", "_gy", "_gu", "_lr", "_k", "_z", "_x2", "_next", "_int",
                 "output", "estimate", "integral_term")

    def __init__(self, f: np.ndarray, gy: np.ndarray, gu: np.ndarray, lr: np.ndarray, k: np.ndarray,
                 dt_s: float, limit_nm: float) -> None:
        self.dt_s = dt_s
        self.limit = limit_nm
        self._f = _rows(f)
        self._gy = tuple(float(v) for v in np.asarray(gy).ravel())
        self._gu = tuple(float(v) for v in np.asarray(gu).ravel())
        self._lr = tuple(float(v) for v in np.asarray(lr).ravel())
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
