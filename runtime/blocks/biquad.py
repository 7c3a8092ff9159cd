"""The biquad filter of the cycle, in transposed direct form II on plain floats: the notch
and biquad of equation (8) (paper, Fig. 6 and section 4.3), used as reference prefilter,
control-action filter or feedback filter. Its coefficients come from runtime.design.filters
(Tustin with prewarping at the numerator frequency).
"""

from __future__ import annotations

import math

from runtime.blocks.filters import check_period


class Biquad:
    """y = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) x, transposed direct form II.

    `update(x)` once per cycle, `reset(value)` to the steady state of a constant input
    `value` (requires a non-zero DC denominator, i.e. no pole at z = 1).
    """

    __slots__ = ("dt_s", "output", "b0", "b1", "b2", "a1", "a2", "_s1", "_s2")

    def __init__(self, b: tuple[float, float, float], a: tuple[float, float], dt_s: float) -> None:
        check_period(dt_s)
        self.dt_s = dt_s
        self.b0, self.b1, self.b2 = (float(v) for v in b)
        self.a1, self.a2 = (float(v) for v in a)
        if not all(math.isfinite(v) for v in (self.b0, self.b1, self.b2, self.a1, self.a2)):
            raise ValueError("biquad coefficients must be finite")
        if not (abs(self.a2) < 1.0 and abs(self.a1) < 1.0 + self.a2):  # Jury: both poles inside |z| < 1
            raise ValueError(f"biquad is unstable (a1={self.a1:g}, a2={self.a2:g})")
        self.reset(0.0)

    def dc_gain(self) -> float:
        """H(z = 1)."""
        return (self.b0 + self.b1 + self.b2) / (1.0 + self.a1 + self.a2)

    def update(self, x: float) -> float:
        y = self.b0 * x + self._s1
        self._s1 = self.b1 * x - self.a1 * y + self._s2
        self._s2 = self.b2 * x - self.a2 * y
        self.output = y
        return y

    def reset(self, value: float = 0.0) -> None:
        """Steady state: input `value`, output dc_gain * value."""
        y = self.dc_gain() * value
        self._s2 = self.b2 * value - self.a2 * y
        self._s1 = self.b1 * value - self.a1 * y + self._s2
        self.output = y
