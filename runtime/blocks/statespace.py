"""A discrete single-input single-output state-space controller with anti-windup, per cycle
in plain floats: the robust synthesis' controller (runtime.design.robust designs A, B, C, D
and the anti-windup gain L)."""

from __future__ import annotations

import numpy as np


class StateSpaceController:
    """u = C x + D e, x[k+1] = A x[k] + B e[k] + L (sat(u) - u) (discrete, one input, one
    output), sat clamping to +-limit_nm: the observer form of Hanus' conditioning technique,
    x[k+1] = (A - L C) x + (B - L D) e + L sat(u). Unclamped, the correction is exactly zero
    and this is the linear controller; clamped, the state follows the applied torque through
    the stable dynamics A - L C instead of the controller's own (near-integral, and for the
    H-infinity design unstable) modes, and leaves the limit as soon as the error asks for it
    (bump-free: the output is C x + D e throughout). L = None: no anti-windup at all.
    After update: `output`, `state_term` (C x)."""

    __slots__ = ("_a", "_b", "_c", "_d", "_l", "_n", "_next", "_x", "limit", "output", "state_term")

    def __init__(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, limit_nm: float,
                 anti_windup_gain: np.ndarray | None = None) -> None:
        self._a = tuple(tuple(float(v) for v in row) for row in np.atleast_2d(a))
        self._b = tuple(float(v) for v in np.asarray(b).ravel())
        self._c = tuple(float(v) for v in np.asarray(c).ravel())
        self._d = float(d)
        self._n = len(self._b)
        gain = np.zeros(self._n) if anti_windup_gain is None else np.asarray(anti_windup_gain, dtype=float).ravel()
        self._l = tuple(float(v) for v in gain)
        self.limit = limit_nm
        self.reset()

    def reset(self) -> None:
        """At rest: the state zero, no output."""
        self._x = [0.0] * self._n
        self._next = [0.0] * self._n
        self.output = self.state_term = 0.0

    def update(self, error: float) -> float:
        """Torque command [N*m] from the velocity error [rad/s]."""
        x, c, n = self._x, self._c, self._n
        acc = 0.0
        for i in range(n):
            acc += c[i] * x[i]
        self.state_term = acc
        u = acc + self._d * error
        limit = self.limit
        applied = limit if u > limit else -limit if u < -limit else u
        a, b, nxt = self._a, self._b, self._next
        for i in range(n):
            row = a[i]
            s = b[i] * error
            for j in range(n):
                s += row[j] * x[j]
            nxt[i] = s
        if applied != u:  # clamped: the state is told the torque actually applied
            excess = applied - u
            gain = self._l
            for i in range(n):
                nxt[i] += gain[i] * excess
        self._x, self._next = nxt, x
        self.output = applied
        return applied
