"""State feedback with a full observer on the motor encoder only, per cycle: the design
(model, K, L) is runtime.design.statefeedback's; here it is plain float arithmetic over
tuples built at construction.

    x = [phi_m, th, w_m, w_l, tau_m, u_old, d_l]   (STATES)
    x^[k|k]   = x^[k|k-1] + L (y[k] - C x^[k|k-1]),  y = phi_m
    x^[k+1|k] = A x^[k|k] + B u[k]
    u = -K [th^, w_m^ - r, w_l^ - r, tau_m^, u_old, z],  z[k+1] = z[k] + dt (w_m^ - r)
"""

from __future__ import annotations

import numpy as np

STATES = ("pm", "th", "wm", "wl", "tm", "u_old", "d_load")
N = len(STATES)


class ObserverStateFeedback:
    """u = -K [th^, w_m^ - r, w_l^ - r, tau_m^, u_old, z] from the motor encoder alone.

    After each update: `estimate` (the seven estimated states, order STATES), `output`.
    """

    __slots__ = ("dt_s", "limit", "_a", "_b", "_l", "_k", "_x", "_next", "_z", "output", "estimate", "integral_term")

    def __init__(self, a: np.ndarray, b: np.ndarray, k: np.ndarray, l: np.ndarray, dt_s: float, limit_nm: float) -> None:
        self.dt_s = dt_s
        self.limit = limit_nm
        self._a = tuple(tuple(float(v) for v in row) for row in np.asarray(a))
        self._b = tuple(float(v) for v in np.asarray(b).ravel())
        self._l = tuple(float(v) for v in np.asarray(l).ravel())
        self._k = tuple(float(v) for v in np.asarray(k).ravel())
        self.reset(0.0)

    def reset(self, position_rad: float) -> None:
        """At rest at the measured position, integrator empty."""
        self._x = [position_rad, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self._next = [0.0] * N
        self._z = 0.0
        self.output = 0.0
        self.integral_term = 0.0
        self.estimate = tuple(self._x)

    def update(self, velocity_ref: float, position_meas: float) -> float:
        """Torque command [N*m] from the motor position [rad] and the velocity reference [rad/s]."""
        x = self._x
        innovation = position_meas - x[0]
        lg = self._l
        for i in range(N):
            x[i] += lg[i] * innovation
        th, wm, wl, tm, u_old = x[1], x[2], x[3], x[4], x[5]
        k = self._k
        z = self._z
        self.integral_term = -k[5] * z
        u = -(k[0] * th + k[1] * (wm - velocity_ref) + k[2] * (wl - velocity_ref) + k[3] * tm + k[4] * u_old + k[5] * z)
        limit = self.limit
        if u > limit or u < -limit:
            u = limit if u > 0 else -limit  # the integrator holds while clamped (anti-windup)
        else:
            self._z = z + self.dt_s * (wm - velocity_ref)
        self.estimate = tuple(x)
        a, b = self._a, self._b
        nxt = self._next
        for i in range(N):
            row = a[i]
            acc = b[i] * u
            for j in range(N):
                acc += row[j] * x[j]
            nxt[i] = acc
        self._x, self._next = nxt, x  # swap the two preallocated lists
        self.output = u
        return u
