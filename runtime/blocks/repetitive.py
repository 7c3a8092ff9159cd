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
