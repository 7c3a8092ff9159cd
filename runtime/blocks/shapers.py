"""Zero-vibration input shapers of equation (10): S3(s) = sum_i A_i exp(-d_i s).

A shaper is a list of impulses (A_i, d_i), sum A_i = 1, designed from the frequency w
[rad/s] and damping xi of the mode it must not excite (Singhose, 2009):

    K = exp(-xi pi / sqrt(1 - xi^2)),  Td = 2 pi / (w sqrt(1 - xi^2))  (damped period)
    ZV  : A = [1, K] / (1 + K),                    d = [0, Td/2]
    ZVD : A = [1, 2K, K^2] / (1 + K)^2,            d = [0, Td/2, Td]
    EI  : A = [(1+V)/4, (1-V)/2, (1+V)/4],         d = [0, Td/2, Td]   (V: tolerated vibration)

EI uses the undamped amplitudes on the damped period, a good approximation for the light
damping of a flexible mode (xi < 0.1); `residual_vibration` gives the exact curve.

Two realisations: `ShapedReference` shifts a reference, which is a pure function of time,
by the exact delays (no state, no rounding); `InputShaper` shapes a sampled signal with a
preallocated delay line and linear interpolation between samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from runtime.blocks.filters import check_period
from runtime.blocks.references import Reference

Impulses = tuple[tuple[float, float], ...]  # (amplitude, delay [s])


def _mode(frequency_rad_s: float, damping: float) -> tuple[float, float]:
    """(K, damped period Td [s]) of a mode."""
    if not (math.isfinite(frequency_rad_s) and frequency_rad_s > 0.0):
        raise ValueError(f"shaper frequency must be finite and > 0 rad/s, got {frequency_rad_s!r}")
    if not (math.isfinite(damping) and 0.0 <= damping < 1.0):
        raise ValueError(f"shaper damping must lie in [0, 1), got {damping!r}")
    root = math.sqrt(1.0 - damping * damping)
    return math.exp(-damping * math.pi / root), 2.0 * math.pi / (frequency_rad_s * root)


def zv(frequency_rad_s: float, damping: float) -> Impulses:
    """Zero-vibration shaper: two impulses, half a damped period apart."""
    k, td = _mode(frequency_rad_s, damping)
    return ((1.0 / (1.0 + k), 0.0), (k / (1.0 + k), 0.5 * td))


def zvd(frequency_rad_s: float, damping: float) -> Impulses:
    """Zero vibration and zero derivative (w.r.t. frequency): three impulses over Td."""
    k, td = _mode(frequency_rad_s, damping)
    n = (1.0 + k) ** 2
    return ((1.0 / n, 0.0), (2.0 * k / n, 0.5 * td), (k * k / n, td))


def ei(frequency_rad_s: float, damping: float, tolerance: float = 0.05) -> Impulses:
    """Extra-insensitive shaper: residual vibration `tolerance` (V) at the design point,
    below V over a wider band than ZVD."""
    if not (math.isfinite(tolerance) and 0.0 <= tolerance < 1.0):
        raise ValueError(f"EI tolerance must lie in [0, 1), got {tolerance!r}")
    _, td = _mode(frequency_rad_s, damping)
    v = tolerance
    return ((0.25 * (1.0 + v), 0.0), (0.5 * (1.0 - v), 0.5 * td), (0.25 * (1.0 + v), td))


def design(kind: str, frequency_rad_s: float, damping: float, tolerance: float = 0.05) -> Impulses:
    """The impulses of a 'zv', 'zvd' or 'ei' shaper."""
    if kind == "zv":
        return zv(frequency_rad_s, damping)
    if kind == "zvd":
        return zvd(frequency_rad_s, damping)
    if kind == "ei":
        return ei(frequency_rad_s, damping, tolerance)
    raise ValueError(f"unknown shaper {kind!r}; expected zv, zvd or ei")


def residual_vibration(impulses: Impulses, frequency_rad_s: float | np.ndarray, damping: float) -> np.ndarray:
    """Residual vibration of a mode (w, xi) after the impulses, as a share of an unshaped
    impulse's (the robustness curve when w sweeps around the design frequency):

        V = exp(-xi w d_n) sqrt((sum A_i e^{xi w d_i} cos(wd d_i))^2 + (sum A_i e^{xi w d_i} sin(wd d_i))^2)
    """
    w = np.asarray(frequency_rad_s, dtype=float)
    wd = w * math.sqrt(1.0 - damping * damping)
    last = max(d for _, d in impulses)
    c = sum(a * np.exp(damping * w * d) * np.cos(wd * d) for a, d in impulses)
    s = sum(a * np.exp(damping * w * d) * np.sin(wd * d) for a, d in impulses)
    return np.exp(-damping * w * last) * np.sqrt(c * c + s * s)


class ShapedReference:
    """A reference convolved with the impulses: at(t) = sum_i A_i ref.at(t - d_i).

    Exact in time (the reference is a function of time), so it adds no rounding; the move
    ends `duration_s` (the last delay) later than the unshaped one.
    """

    __slots__ = ("reference", "impulses", "end_s", "duration_s")

    def __init__(self, reference: Reference, impulses: Sequence[tuple[float, float]]) -> None:
        if abs(sum(a for a, _ in impulses) - 1.0) > 1e-9:
            raise ValueError("shaper amplitudes must sum to 1 (unity gain)")
        self.reference = reference
        self.impulses = tuple((float(a), float(d)) for a, d in impulses)
        self.duration_s = max(d for _, d in self.impulses)
        self.end_s = reference.end_s + self.duration_s

    def at(self, t_s: float) -> tuple[float, float, float]:
        x = v = acc = 0.0
        ref = self.reference
        for amplitude, delay_s in self.impulses:
            xi, vi, ai = ref.at(t_s - delay_s)
            x += amplitude * xi
            v += amplitude * vi
            acc += amplitude * ai
        return (x, v, acc)


class InputShaper:
    """Shaper on a sampled signal: y[k] = sum_i A_i x(k dt - d_i), the delayed samples
    taken from a preallocated delay line with linear interpolation between samples."""

    __slots__ = ("dt_s", "output", "_taps", "_buffer", "_index", "_size")

    def __init__(self, impulses: Sequence[tuple[float, float]], dt_s: float) -> None:
        check_period(dt_s)
        self.dt_s = dt_s
        taps = []
        for amplitude, delay_s in impulses:
            whole = int(math.floor(delay_s / dt_s + 1e-9))
            frac = delay_s / dt_s - whole
            taps.append((amplitude * (1.0 - frac), whole))
            if frac > 1e-9:
                taps.append((amplitude * frac, whole + 1))
        self._taps = tuple(taps)
        self._size = max(n for _, n in taps) + 1
        self._buffer = [0.0] * self._size
        self._index = 0
        self.output = 0.0

    def update(self, x: float) -> float:
        size, buf = self._size, self._buffer
        index = self._index
        buf[index] = x
        y = 0.0
        for weight, lag in self._taps:
            y += weight * buf[(index - lag) % size]
        self._index = (index + 1) % size
        self.output = y
        return y

    def reset(self, value: float = 0.0) -> None:
        """Steady state: every stored sample `value`."""
        self._buffer[:] = [value] * self._size  # in place, the list is preallocated
        self.output = value
