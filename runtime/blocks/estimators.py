"""Estimators of the cycle: velocity from encoder positions.

The encoder gives positions quantised to 2 pi/20000 rad (paper, section 2); one count
per 1 ms cycle is already 0.31 rad/s, so the raw backward difference is noisy and is
smoothed by a first-order low-pass before it feeds a velocity loop.
"""

from __future__ import annotations

from runtime.blocks.filters import check_period, lowpass1_alpha


class EncoderVelocity:
    """Velocity [rad/s] = LowPass1((p[k] - p[k-1]) / dt), the low-pass exact ZOH.

    For a constant speed w the estimate after n cycles from a primed standstill is
    exactly w (1 - exp(-2 pi fc n dt)). Until it has a previous position (after
    construction) the first update returns the held estimate, 0, and only records the
    position; reset(position_rad) supplies that position instead, so a jump between
    an old and a new position never shows up as a velocity spike.
    """

    __slots__ = (
        "cutoff_hz",
        "dt_s",
        "velocity_rad_s",
        "_alpha",
        "_inv_dt",
        "_position_prev",
        "_primed",
    )

    def __init__(self, cutoff_hz: float, dt_s: float) -> None:
        check_period(dt_s)
        if not cutoff_hz > 0.0:
            raise ValueError(f"cutoff_hz must be > 0, got {cutoff_hz!r}")
        self.cutoff_hz = cutoff_hz
        self.dt_s = dt_s
        self._alpha = lowpass1_alpha(cutoff_hz, dt_s)
        self._inv_dt = 1.0 / dt_s
        self.velocity_rad_s = 0.0
        self._position_prev = 0.0
        self._primed = False

    def update(self, position_rad: float) -> float:
        v = self.velocity_rad_s
        if self._primed:
            v += self._alpha * ((position_rad - self._position_prev) * self._inv_dt - v)
            self.velocity_rad_s = v
        else:
            self._primed = True
        self._position_prev = position_rad
        return v

    def reset(self, position_rad: float, velocity_rad_s: float = 0.0) -> None:
        """Restart from a known position and speed (default standstill): at standstill
        the next update at the same position returns exactly 0, and no stale position
        is ever differenced against a new one."""
        self._position_prev = position_rad
        self.velocity_rad_s = velocity_rad_s
        self._primed = True
