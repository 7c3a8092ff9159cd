"""Disturbance observer (DOB) on the motor side (paper, section 4.2).

Nominal plant: a rigid inertia J (motor plus load side) behind the drive's delay and
current-loop lag. The torque that actually reached the shaft is modelled by passing the
command through the nominal lag and delay; what the measured acceleration needs beyond it
is the disturbance:

    u_a[k]  = lag(delay(u[k]))                      nominal applied torque [N*m]
    d^[k]   = Q( J (w[k] - w[k-1]) / dt - u_a[k-1] )  Q: first-order low-pass at cutoff_hz,
                                                    u_a[k-1] the torque applied over period k-1
    u[k]    = u_c[k] - d^[k]                        compensation, clamped to the limit

The acceleration over period k-1 is caused by the torque applied during it (u_a[k-1]);
Q's cutoff sets how fast a load torque is seen and must stay below the flexible mode,
which the rigid nominal model does not know.
"""

from __future__ import annotations

import math

from runtime.blocks.filters import check_period, lowpass1_alpha


class DisturbanceObserver:
    """After update: `estimate_nm` (d^) and `output`."""

    __slots__ = ("dt_s", "inertia", "limit", "estimate_nm", "output", "_q", "_lag", "_applied", "_delayed_prev",
                 "_w_prev", "_frac")

    def __init__(self, inertia_kg_m2: float, cutoff_hz: float, lag_s: float, delay_s: float, dt_s: float,
                 limit_nm: float) -> None:
        check_period(dt_s)
        if not (math.isfinite(inertia_kg_m2) and inertia_kg_m2 > 0.0):
            raise ValueError(f"inertia_kg_m2 must be > 0, got {inertia_kg_m2!r}")
        if delay_s > dt_s:
            raise ValueError(f"the DOB models at most one period of delay, got {delay_s} s at {dt_s} s")
        self.dt_s, self.inertia, self.limit = dt_s, inertia_kg_m2, limit_nm
        self._q = lowpass1_alpha(cutoff_hz, dt_s)
        self._lag = -math.expm1(-dt_s / lag_s) if lag_s > 0.0 else 1.0
        self._frac = delay_s / dt_s  # share of a period the previous command still acts
        self.reset(0.0)

    def reset(self, velocity_rad_s: float) -> None:
        self.estimate_nm = self.output = 0.0
        self._applied = self._delayed_prev = 0.0  # torque applied over the last period, command in flight
        self._w_prev = velocity_rad_s

    def update(self, torque_cmd_nm: float, velocity_rad_s: float) -> float:
        """The compensated torque command [N*m] for this cycle."""
        raw = self.inertia * (velocity_rad_s - self._w_prev) / self.dt_s - self._applied  # over the last period
        d = self.estimate_nm + self._q * (raw - self.estimate_nm)
        self.estimate_nm = d
        u = torque_cmd_nm - d
        limit = self.limit
        u = limit if u > limit else -limit if u < -limit else u
        delayed = self._frac * self._delayed_prev + (1.0 - self._frac) * u  # average command over the period
        self._delayed_prev = u
        self._applied += self._lag * (delayed - self._applied)
        self._w_prev = velocity_rad_s
        self.output = u
        return u
