"""Plug-in repetitive control (paper, section 4.4): an internal model of a periodic
disturbance (period N samples) with a robustness filter, added to the feedback controller's
torque. At constant speed the torque ripple and cogging (periodic in motor angle) and the
load imbalance (periodic in load angle) are periodic in time with the revolution's period.

    v[k] = sum_i q_i ( v[k - N + i] + kr e[k - N + lead + i] ),   i = -1, 0, 1
    u[k] = u_feedback[k] + v[k]

q = (1/4, 1/2, 1/4) is a zero-phase FIR low-pass (the robustness filter: no learning where the
loop model is not trusted); `lead` samples of phase advance make up for the delay and the lags.
Delay lines are preallocated lists indexed modulo their length: no allocation per cycle.
"""

from __future__ import annotations

import math

from runtime.blocks.filters import check_period

_Q = (0.25, 0.5, 0.25)


class RepetitiveController:
    """After update: `output` (v[k], N*m). Off (output 0, nothing learnt) until `start()`."""

    __slots__ = ("dt_s", "period_samples", "gain", "lead", "output", "_v", "_e", "_k", "_size", "_on")

    def __init__(self, period_samples: int, gain: float, lead: int, dt_s: float) -> None:
        check_period(dt_s)
        if period_samples < 4:
            raise ValueError(f"the repetitive period must be at least 4 samples, got {period_samples}")
        if not 0 <= lead <= period_samples - 2:
            raise ValueError(f"lead must lie in [0, {period_samples - 2}] samples, got {lead}")
        self.dt_s, self.period_samples, self.gain, self.lead = dt_s, period_samples, gain, lead
        self._size = period_samples + 2
        self._v = [0.0] * self._size
        self._e = [0.0] * self._size
        self._k = 0
        self._on = False
        self.output = 0.0

    def start(self) -> None:
        """Begin learning from this cycle on, from an empty memory."""
        self._v[:] = [0.0] * self._size
        self._e[:] = [0.0] * self._size
        self._on = True

    def update(self, error: float) -> float:
        """v[k] [N*m] from the velocity error e[k] = r - w [rad/s] of this cycle."""
        size, k = self._size, self._k
        e, v = self._e, self._v
        e[k % size] = error
        if not self._on:
            self._k = k + 1
            return 0.0
        n, lead, kr = self.period_samples, self.lead, self.gain
        out = 0.0
        for i in (-1, 0, 1):
            out += _Q[i + 1] * (v[(k - n + i) % size] + kr * e[(k - n + lead + i) % size])
        v[k % size] = out
        self._k = k + 1
        self.output = out
        return out


class HarmonicCanceller:
    """Repetitive control restricted to chosen harmonics of the period, each with its own
    phase and gain from the loop model (an internal model per harmonic):

        u[k]  = sum_h Re(U_h e^{j theta_h[k]}),   theta_h = h w0 t
        U_h  += g e[k] e^{-j theta_h[k]} / S_h

    S_h is the loop's response from an added torque to the velocity at harmonic h, so that
    e = -S_h (U_h + D_h) gives, averaged over a period, E <- (1 - g/2) E for every harmonic:
    each converges alike, whatever the loop's phase there. Plain floats per cycle."""

    __slots__ = ("dt_s", "w0", "gain", "output", "_orders", "_inv_re", "_inv_im", "_re", "_im", "_t", "_on")

    def __init__(self, orders: list[int], fundamental_rad_s: float, responses: list[complex], gain: float,
                 dt_s: float) -> None:
        check_period(dt_s)
        if len(orders) != len(responses) or not orders:
            raise ValueError("one loop response per harmonic order is needed")
        self.dt_s, self.w0, self.gain = dt_s, fundamental_rad_s, gain
        self._orders = tuple(float(h) for h in orders)
        inverse = [1.0 / complex(s) for s in responses]
        self._inv_re = tuple(z.real for z in inverse)
        self._inv_im = tuple(z.imag for z in inverse)
        self._re = [0.0] * len(orders)
        self._im = [0.0] * len(orders)
        self._t = 0.0
        self._on = False
        self.output = 0.0

    def start(self) -> None:
        self._re[:] = [0.0] * len(self._re)
        self._im[:] = [0.0] * len(self._im)
        self._t = 0.0
        self._on = True

    def update(self, error: float) -> float:
        """The cancelling torque [N*m] for this cycle from the velocity error [rad/s]."""
        if not self._on:
            return 0.0
        out = 0.0
        g = self.gain * error
        for i, h in enumerate(self._orders):
            theta = h * self.w0 * self._t
            c, s = math.cos(theta), math.sin(theta)
            re, im = self._re[i], self._im[i]
            out += re * c - im * s
            er, ei = g * c, -g * s  # g e e^{-j theta}
            ir, ii = self._inv_re[i], self._inv_im[i]
            self._re[i] = re + er * ir - ei * ii
            self._im[i] = im + er * ii + ei * ir
        self._t += self.dt_s
        self.output = out
        return out
