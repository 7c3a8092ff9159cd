"""Reference signals and motion profiles, evaluated at a time.

`at(t_s)` (t_s in seconds since the experiment start) returns (value, rate, accel):
the value and its first and second time derivatives, so that a cascade can feed the
rate and accel forward (paper, section 4.3: profiles must be smooth enough for the
feedforward that uses them). A profile is a pure function of time: no state, no
clock, the same answer for the same t_s. Every piece is right-continuous: at a corner
the value of the segment that starts there is returned.

Point-to-point moves (Trapezoid, SCurve) are rest-to-rest: (0, 0, 0) before at_s and
exactly (distance, 0, 0) from at_s + duration_s on. Both are symmetric in time, so the
second half is evaluated as the mirror of the first, x(t) = d - x(T - t), which is
what makes the end exact rather than the sum of rounded segments.
"""

from __future__ import annotations

import math
from typing import Protocol


_REST = (0.0, 0.0, 0.0)


class Reference(Protocol):
    """A signal of time; `end_s` is when it stops changing (the last corner)."""

    end_s: float

    def at(self, t_s: float) -> tuple[float, float, float]:
        """(value, rate, accel) at t_s."""
        ...


def _check_limit(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")


class Step:
    """0 before at_s, `value` from at_s on (its derivatives, Dirac pulses, are left out)."""

    __slots__ = ("at_s", "value", "end_s", "_held")

    def __init__(self, value: float, at_s: float = 0.0) -> None:
        self.at_s = at_s
        self.value = value
        self.end_s = at_s
        self._held = (value, 0.0, 0.0)

    def at(self, t_s: float) -> tuple[float, float, float]:
        return self._held if t_s >= self.at_s else _REST


class Ramp:
    """0 before at_s, slope_per_s * (t - at_s) for duration_s, then its end value."""

    __slots__ = ("at_s", "slope_per_s", "duration_s", "end_s", "_held")

    def __init__(self, slope_per_s: float, duration_s: float, at_s: float = 0.0) -> None:
        _check_limit("duration_s", duration_s)
        self.at_s = at_s
        self.slope_per_s = slope_per_s
        self.duration_s = duration_s
        self.end_s = at_s + duration_s
        self._held = (slope_per_s * duration_s, 0.0, 0.0)

    def at(self, t_s: float) -> tuple[float, float, float]:
        if t_s < self.at_s:
            return _REST
        if t_s < self.end_s:  # compared with end_s itself, so that at(end_s) is the end
            return (self.slope_per_s * (t_s - self.at_s), self.slope_per_s, 0.0)
        return self._held


class _RestToRest:
    """A symmetric rest-to-rest move of `distance`; subclasses give the first half."""

    __slots__ = ("at_s", "distance", "duration_s", "end_s", "_sign", "_half_s", "_held")

    def _start(self, distance: float, at_s: float, duration_s: float) -> None:
        self.at_s = at_s
        self.distance = distance
        self.duration_s = duration_s
        self.end_s = at_s + duration_s
        self._sign = -1.0 if distance < 0.0 else 1.0
        self._half_s = 0.5 * duration_s
        self._held = (distance, 0.0, 0.0)

    def _first_half(self, tau: float) -> tuple[float, float, float]:
        raise NotImplementedError

    def at(self, t_s: float) -> tuple[float, float, float]:
        if t_s < self.at_s:
            return _REST
        if t_s >= self.end_s:  # compared with end_s itself: at(end_s) is exactly the end
            return self._held
        tau = t_s - self.at_s
        s = self._sign
        if tau < self._half_s:
            x, v, a = self._first_half(tau)
            return (s * x, s * v, s * a)
        sigma = self.duration_s - tau  # time to the end; mirror: x(t) = d - x(T - t)
        if sigma < 0.0:  # t_s - at_s rounded past the duration while t_s < end_s
            sigma = 0.0
        x, v, a = self._first_half(sigma)
        return (self.distance - s * x, s * v, -s * a)


class Trapezoid(_RestToRest):
    """Constant accel to the peak rate, cruise, constant decel (triangular when short).

    |d| >= v^2/a: peak v, accel time v/a, duration |d|/v + v/a;
    else:         peak sqrt(|d| a), accel time sqrt(|d|/a), duration 2 sqrt(|d|/a).
    """

    __slots__ = ("max_rate", "max_accel", "peak_rate", "accel_time_s", "_accel_end")

    def __init__(
        self, distance: float, max_rate: float, max_accel: float, at_s: float = 0.0
    ) -> None:
        _check_limit("max_rate", max_rate)
        _check_limit("max_accel", max_accel)
        self.max_rate = max_rate
        self.max_accel = max_accel
        d = abs(distance)
        self.peak_rate = min(max_rate, math.sqrt(d * max_accel))
        self.accel_time_s = self.peak_rate / max_accel
        cruise_s = max(0.0, d / max_rate - self.accel_time_s) if self.peak_rate == max_rate else 0.0
        self._accel_end = 0.5 * self.peak_rate * self.accel_time_s  # distance at accel end
        self._start(distance, at_s, 2.0 * self.accel_time_s + cruise_s)

    def _first_half(self, tau: float) -> tuple[float, float, float]:
        a = self.max_accel
        if tau < self.accel_time_s:
            return (0.5 * a * tau * tau, a * tau, a)
        v = self.peak_rate
        return (self._accel_end + v * (tau - self.accel_time_s), v, 0.0)


class SCurve(_RestToRest):
    """Jerk-limited (double-S, 7 segments) rest-to-rest move.

    Accel phase of length Ta: jerk +j for Tj, constant accel ap = j Tj, jerk -j for Tj;
    then cruise for Tv at the peak rate vp = ap (Ta - Tj); then the mirror image.
    Biagiotti & Melchiorri, Trajectory Planning for Automatic Machines, sec. 3.4:
      a_max reached iff v_max j >= a_max^2: Tj = a/j, Ta = Tj + v/a; else Tj = sqrt(v/j), Ta = 2 Tj;
      Tv = |d|/v - Ta; if Tv < 0 v_max is not reached and vp solves |d| = vp Ta(vp):
        |d| >= 2 a^3/j^2:  vp = 2|d| / (a/j + sqrt((a/j)^2 + 4|d|/a))  (a_max still reached)
        else:               Tj = (|d|/(2j))^(1/3), Ta = 2 Tj.
    Full case duration: |d|/v + v/a + a/j.
    """

    __slots__ = (
        "max_rate", "max_accel", "max_jerk", "peak_rate", "peak_accel",
        "jerk_time_s", "accel_time_s", "_v1", "_x1", "_x3",
    )  # fmt: skip

    def __init__(
        self, distance: float, max_rate: float, max_accel: float, max_jerk: float, at_s: float = 0.0
    ) -> None:
        for name, value in (
            ("max_rate", max_rate),
            ("max_accel", max_accel),
            ("max_jerk", max_jerk),
        ):
            _check_limit(name, value)
        self.max_rate, self.max_accel, self.max_jerk = max_rate, max_accel, max_jerk
        d = abs(distance)
        jerk_s, accel_s, cruise_s = _double_s_times(d, max_rate, max_accel, max_jerk)
        self.jerk_time_s, self.accel_time_s = jerk_s, accel_s
        self.peak_accel = max_jerk * jerk_s
        self.peak_rate = self.peak_accel * (accel_s - jerk_s)
        self._v1 = 0.5 * self.peak_accel * jerk_s  # rate at the end of the first jerk segment
        self._x1 = self._v1 * jerk_s / 3.0  # j Tj^3 / 6
        self._x3 = 0.5 * self.peak_rate * accel_s  # distance at the end of the accel phase
        self._start(distance, at_s, 2.0 * accel_s + cruise_s)

    def _first_half(self, tau: float) -> tuple[float, float, float]:
        j = self.max_jerk
        tj = self.jerk_time_s
        if tau < tj:  # jerk +j from rest
            return (j * tau * tau * tau / 6.0, 0.5 * j * tau * tau, j * tau)
        ta = self.accel_time_s
        if tau < ta - tj:  # constant accel
            ap, s = self.peak_accel, tau - tj
            return (self._x1 + self._v1 * s + 0.5 * ap * s * s, self._v1 + ap * s, ap)
        if tau < ta:  # jerk -j, written from the end of the accel phase (sigma = Ta - tau)
            s, vp = ta - tau, self.peak_rate
            return (self._x3 - vp * s + j * s * s * s / 6.0, vp - 0.5 * j * s * s, j * s)
        return (self._x3 + self.peak_rate * (tau - ta), self.peak_rate, 0.0)


def _double_s_times(d: float, v: float, a: float, j: float) -> tuple[float, float, float]:
    """(Tj, Ta, Tv) of a symmetric rest-to-rest double-S move of |distance| d."""
    if v * j >= a * a:
        jerk_s, accel_s = a / j, a / j + v / a
    else:
        jerk_s = math.sqrt(v / j)
        accel_s = 2.0 * jerk_s
    cruise_s = d / v - accel_s
    if cruise_s >= 0.0:
        return jerk_s, accel_s, cruise_s
    if d * j * j >= 2.0 * a * a * a:  # a_max reached, v_max not
        c = a / j
        peak_rate = 2.0 * d / (c + math.sqrt(c * c + 4.0 * d / a))
        return c, c + peak_rate / a, 0.0
    jerk_s = (0.5 * d / j) ** (1.0 / 3.0)  # neither reached
    return jerk_s, 2.0 * jerk_s, 0.0


class Sequence:
    """The sum of its items, each on its own clock (`at_s`)."""

    __slots__ = ("items", "end_s")

    def __init__(self, items: list[Reference]) -> None:
        if not items:
            raise ValueError("a Sequence needs at least one item")
        self.items = tuple(items)
        self.end_s = max(item.end_s for item in self.items)

    def at(self, t_s: float) -> tuple[float, float, float]:
        x = v = a = 0.0
        for item in self.items:
            xi, vi, ai = item.at(t_s)
            x += xi
            v += vi
            a += ai
        return (x, v, a)
