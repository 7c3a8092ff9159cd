"""Input shapers of equation (10), S3(s) = sum_i A_i exp(-d_i s), per cycle: the impulses
(A_i, d_i), sum A_i = 1, come from runtime.design.shapers (ZV, ZVD, EI on a mode).

Two realisations: `ShapedReference` shifts a reference, which is a pure function of time,
by the exact delays (no state, no rounding); `InputShaper` shapes a sampled signal with a
preallocated delay line and linear interpolation between samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from runtime.blocks.filters import check_period
from runtime.blocks.references import Reference

Impulses = tuple[tuple[float, float], ...]  # (amplitude, delay [s])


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
