"""Low-pass filters of the cycle: feedback filters on a measured velocity, torque
(current reference) filters on a command (paper, Fig. 5 and section 4.2).

Each filter is a tiny object with its sample period fixed at construction,
`update(x) -> y` once per cycle and `reset(value)` to a steady state. Both have unity
DC gain. The hot paths are plain float arithmetic on slot attributes.
"""

from __future__ import annotations

import math



def check_period(dt_s: float) -> None:
    """Raise ValueError unless `dt_s` is a usable sample period (finite, > 0)."""
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise ValueError(f"sample period dt_s must be finite and > 0, got {dt_s!r}")


def _check_cutoff(cutoff_hz: float) -> None:
    if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
        raise ValueError(f"cutoff_hz must be finite and > 0, got {cutoff_hz!r}")


def lowpass1_alpha(cutoff_hz: float, dt_s: float) -> float:
    """Gain a of y += a*(x - y): exact ZOH discretisation of 1/(tau s + 1), tau = 1/(2 pi fc).

    a = 1 - exp(-dt/tau); expm1 keeps the precision when fc*dt is tiny.
    """
    return -math.expm1(-2.0 * math.pi * cutoff_hz * dt_s)


class Passthrough:
    """The absent filter: `update(x)` returns x."""

    __slots__ = ()

    def update(self, x: float) -> float:
        return x

    def reset(self, value: float = 0.0) -> None:
        """Nothing to reset."""


class LowPass1:
    """First-order low-pass 1/(s/(2 pi fc) + 1), exact ZOH: y[k] = y[k-1] + a*(x[k] - y[k-1]).

    The output at k already reacts to x[k] (H(z) = a z / (z - (1 - a))), so after n
    updates with a unit step the output is exactly 1 - exp(-2 pi fc n dt), the
    continuous step response sampled at n*dt. Stable for every fc and dt (0 < a < 1).
    """

    __slots__ = ("cutoff_hz", "dt_s", "output", "_alpha")

    def __init__(self, cutoff_hz: float, dt_s: float) -> None:
        _check_cutoff(cutoff_hz)
        check_period(dt_s)
        self.cutoff_hz = cutoff_hz
        self.dt_s = dt_s
        self._alpha = lowpass1_alpha(cutoff_hz, dt_s)
        self.output = 0.0

    def update(self, x: float) -> float:
        y = self.output
        y += self._alpha * (x - y)
        self.output = y
        return y

    def reset(self, value: float = 0.0) -> None:
        """Steady state at `value`: a constant input `value` then gives `value`."""
        self.output = value


class LowPass2:
    """Second-order low-pass w0^2/(s^2 + 2 zeta w0 s + w0^2), w0 = 2 pi fc.

    Discretised by Tustin with prewarping at the cutoff: s = (w0/c)(z-1)/(z+1),
    c = tan(w0 dt/2). So the discrete response equals the continuous one exactly at
    DC (gain 1) and at fc (|H| = 1/(2 zeta), phase -90 deg); elsewhere it is close
    for fc << 1/dt. Implemented as a biquad in transposed direct form II
    (b1 = 2 b0, b2 = b0). The cutoff must lie below the Nyquist frequency 1/(2 dt).
    """

    __slots__ = ("cutoff_hz", "damping", "dt_s", "output", "_b0", "_a1", "_a2", "_s1", "_s2")

    def __init__(self, cutoff_hz: float, damping: float, dt_s: float) -> None:
        _check_cutoff(cutoff_hz)
        check_period(dt_s)
        if not (math.isfinite(damping) and damping > 0.0):
            raise ValueError(f"damping must be finite and > 0, got {damping!r}")
        nyquist_hz = 0.5 / dt_s
        if cutoff_hz >= nyquist_hz:
            raise ValueError(
                f"LowPass2 cutoff {cutoff_hz:g} Hz must be below the Nyquist frequency "
                f"{nyquist_hz:g} Hz of a {dt_s:g} s loop; use a lower cutoff or lowpass1"
            )
        self.cutoff_hz = cutoff_hz
        self.damping = damping
        self.dt_s = dt_s
        self._b0, self._a1, self._a2 = _tustin_coefficients(cutoff_hz, damping, dt_s)
        self.reset(0.0)

    def update(self, x: float) -> float:
        b0x = self._b0 * x
        y = b0x + self._s1
        self._s1 = b0x + b0x - self._a1 * y + self._s2
        self._s2 = b0x - self._a2 * y
        self.output = y
        return y

    def reset(self, value: float = 0.0) -> None:
        """Steady state at `value` (input and output both `value`, 4 b0 = 1 + a1 + a2)."""
        b0v = self._b0 * value
        self._s2 = b0v - self._a2 * value
        self._s1 = b0v + b0v - self._a1 * value + self._s2
        self.output = value


def _tustin_coefficients(
    cutoff_hz: float, damping: float, dt_s: float
) -> tuple[float, float, float]:
    """(b0, a1, a2) of H(z) = c^2 (z+1)^2 / ((z-1)^2 + 2 zeta c (z^2-1) + c^2 (z+1)^2),
    c = tan(w0 dt/2): w0^2/(s^2 + 2 zeta w0 s + w0^2) with s = (w0/c)(z-1)/(z+1)."""
    c = math.tan(math.pi * cutoff_hz * dt_s)
    c2 = c * c
    n = 1.0 + 2.0 * damping * c + c2
    return c2 / n, 2.0 * (c2 - 1.0) / n, (1.0 - 2.0 * damping * c + c2) / n
