"""PID with derivative on the measurement, conditional-integration anti-windup and
bumpless gain changes: the velocity controller of the cascade (paper, Fig. 5).

Discrete law, one `update` per cycle of period dt (k is the cycle index):

    e[k] = r[k] - y[k]
    P[k] = kp e[k]
    I[k] = I[k-1] + ki dt e[k]                      backward Euler, stored in output units
    v[k] = v[k-1] + a ((y[k] - y[k-1])/dt - v[k-1])  a = 1 - exp(-dt/tau_d)
    D[k] = -kd v[k]                                  derivative of y, not of e: no kick
    u[k] = clamp(P + I + D + ff, -limit, +limit)

v is the first-order low-pass (time constant tau_d = derivative_filter_s) of dy/dt,
discretised exactly for a measurement that is linear between samples (ramp-invariant):
for a ramp y = s t the filtered rate is exactly s (1 - exp(-t/tau_d)) at every sample.
Transfer functions, for reference and for the tests against python-control:
I: ki dt z/(z-1) on e; D: -kd a (z-1) / (dt (z - (1-a))) on y.

Anti-windup by conditional integration: while the output is clamped, the integrator
takes its increment only as far as keeps P + I + D + ff within the limit, so it never
grows while the output sits at the limit and the output leaves the limit as soon as
the error turns. Storing I in output units makes a change of ki bumpless by itself;
changes of kp and kd move the integrator by the opposite of their step (see set_gain).
"""

from __future__ import annotations

import math

from runtime.blocks.filters import check_period

_GAINS = ("kp", "ki", "kd")


def _check_nonnegative(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


def _check_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")


class Pid:
    """u = clamp(kp e + I + D + ff); see the module docstring for the discrete law.

    After each update, p_term, i_term, d_term (output units), output and saturated
    (True when the output was clamped) are readable for telemetry.
    """

    __slots__ = (
        "dt_s", "derivative_filter_s", "output_limit",
        "p_term", "i_term", "d_term", "output", "saturated",
        "_kp", "_ki", "_kd", "_ki_dt", "_alpha", "_inv_dt",
        "_rate", "_measurement_prev", "_error", "_primed",
    )  # fmt: skip

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float,
        dt_s: float,
        derivative_filter_s: float,
        output_limit: float,
    ) -> None:
        for name, value in (("kp", kp), ("ki", ki), ("kd", kd)):
            _check_nonnegative(name, value)
        check_period(dt_s)
        _check_positive("derivative_filter_s", derivative_filter_s)
        _check_positive("output_limit", output_limit)
        self.dt_s = dt_s
        self.derivative_filter_s = derivative_filter_s
        self.output_limit = output_limit
        self._kp, self._ki, self._kd = kp, ki, kd
        self._ki_dt = ki * dt_s
        self._inv_dt = 1.0 / dt_s
        self._alpha = -math.expm1(-dt_s / derivative_filter_s)  # exact first-order lag
        self.reset(0.0)

    @property
    def kp(self) -> float:
        """Proportional gain [output/error]; change it with set_gain."""
        return self._kp

    @property
    def ki(self) -> float:
        """Integral gain [output/(error*s)]; change it with set_gain."""
        return self._ki

    @property
    def kd(self) -> float:
        """Derivative gain [output*s/error]; change it with set_gain."""
        return self._kd

    def update(self, setpoint: float, measurement: float, feedforward: float = 0.0) -> float:
        """One cycle: the clamped output for this cycle's setpoint and measurement.

        Written flat on purpose (no helper calls unless the output saturates): it runs
        every cycle of the real-time loop.
        """
        error = setpoint - measurement
        rate = self._rate
        if self._primed:
            rate += self._alpha * ((measurement - self._measurement_prev) * self._inv_dt - rate)
            self._rate = rate
        else:  # first sample after reset: no history, so no derivative kick
            self._primed = True
        self._measurement_prev = measurement
        self._error = error
        p = self._kp * error
        d = -self._kd * rate
        i_prev = self.i_term
        i = i_prev + self._ki_dt * error
        u = p + i + d + feedforward
        self.p_term = p
        self.d_term = d
        limit = self.output_limit
        if -limit <= u <= limit:
            self.i_term = i
            self.saturated = False
        else:
            u = self._saturate(u, i, i_prev, p + d + feedforward, limit)
        self.output = u
        return u

    def _saturate(self, u: float, i: float, i_prev: float, rest: float, limit: float) -> float:
        """Clamp u; integrate only as far as keeps rest + I within the limit.

        A non-finite u (from a NaN or infinite input) comes out as NaN rather than as a
        full-torque bound, so that the safety supervisor sees the fault; the state stays
        NaN until reset().
        """
        if u - u != 0.0:  # NaN or infinity
            self.i_term = math.nan
            self.saturated = False
            return math.nan
        bound = limit if u > 0.0 else -limit
        if (i - i_prev) * bound > 0.0:  # this cycle's increment pushes into the limit
            i_edge = bound - rest  # I that puts the unclamped output exactly on the limit
            i = i_edge if (i_edge - i_prev) * bound > 0.0 else i_prev
        self.i_term = i
        self.saturated = True
        return bound

    def reset(self, integral: float = 0.0) -> None:
        """Restart: I := integral (output units); the derivative restarts at zero from
        the next measurement, so a jump between the last and the next one gives no kick."""
        self.i_term = integral
        self.p_term = 0.0
        self.d_term = 0.0
        self.output = 0.0
        self.saturated = False
        self._rate = 0.0
        self._measurement_prev = 0.0
        self._error = 0.0
        self._primed = False

    def set_gain(self, name: str, value: float) -> None:
        """Change 'kp', 'ki' or 'kd' bumplessly.

        I holds ki's contribution, so ki changes only future increments. A kp (kd) step
        would move the output by dkp * e (-dkd * v) at the last sample; I absorbs the
        opposite, so the next output differs from the unchanged law only by
        dkp * (e[k] - e[k-1]) (and dkd * (v[k-1] - v[k])). With ki = 0 that correction
        stays in I until reset().
        """
        if name not in _GAINS:
            raise ValueError(f"unknown gain {name!r}; expected one of {', '.join(_GAINS)}")
        _check_nonnegative(name, value)
        if name == "kp":
            self.i_term -= (value - self._kp) * self._error
            self._kp = value
        elif name == "ki":
            self._ki = value
            self._ki_dt = value * self.dt_s
        else:
            self.i_term += (value - self._kd) * self._rate
            self._kd = value
