"""Motion profiles smooth up to the 4th derivative of position (snap), for the
model-inverse feedforward of eq. (9) (paper, section 4.3).

`derivatives(t_s)` returns (x, v, a, jerk, snap). Each reference type has a
`smooth_order`: the highest derivative of position that stays bounded (step 0, ramp 1,
trapezoid 2, S-curve 3, this polynomial 5). Eq. (9) needs a bounded snap, so a
feedforward asks for smooth_order >= 4 (`check_smooth_enough`).

PolynomialMove: the rest-to-rest polynomial of degree 9 whose derivatives 1 to 4 vanish
at both ends (Biagiotti & Melchiorri, sec. 2.1.8):

    x(t) = d (126 s^5 - 420 s^6 + 540 s^7 - 315 s^8 + 70 s^9),  s = (t - at_s)/T
"""

from __future__ import annotations

import math

_POLY9 = (0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0)  # powers 0..9 of s
SMOOTH_ORDER = {"step": 0, "ramp": 1, "trapezoid": 2, "scurve": 3, "polynomial": 5}
_REST5 = (0.0, 0.0, 0.0, 0.0, 0.0)


def _derivative(coefficients: tuple[float, ...]) -> tuple[float, ...]:
    return tuple(i * c for i, c in enumerate(coefficients))[1:]


class PolynomialMove:
    """Rest-to-rest move of `distance` in `duration_s`, smooth to the snap (smooth_order 5).

    Peak rate 2.4609 d/T, peak accel 9.3750 d/T^2 (at s = 0.5 and s = 0.2764).
    """

    __slots__ = ("at_s", "distance", "duration_s", "end_s", "smooth_order", "_coefficients", "_held")

    def __init__(self, distance: float, duration_s: float, at_s: float = 0.0) -> None:
        if not (math.isfinite(duration_s) and duration_s > 0.0):
            raise ValueError(f"duration_s must be finite and > 0, got {duration_s!r}")
        self.at_s, self.distance, self.duration_s = at_s, distance, duration_s
        self.end_s = at_s + duration_s
        self.smooth_order = SMOOTH_ORDER["polynomial"]
        rows, c = [], _POLY9
        for order in range(5):  # scaled so that row n gives the n-th time derivative
            scale = distance / duration_s**order
            rows.append(tuple(scale * v for v in c))
            c = _derivative(c)
        self._coefficients = tuple(rows)
        self._held = (distance, 0.0, 0.0, 0.0, 0.0)

    def derivatives(self, t_s: float) -> tuple[float, float, float, float, float]:
        """(x, v, a, jerk, snap) at t_s; rest before at_s, (distance, 0, ...) after the end."""
        if t_s < self.at_s:
            return _REST5
        if t_s >= self.end_s:
            return self._held
        s = (t_s - self.at_s) / self.duration_s
        out = []
        for row in self._coefficients:
            y = 0.0
            for c in reversed(row):  # Horner
                y = y * s + c
            out.append(y)
        return (out[0], out[1], out[2], out[3], out[4])

    def at(self, t_s: float) -> tuple[float, float, float]:
        x, v, a, _, _ = self.derivatives(t_s)
        return (x, v, a)


def smooth_order(reference: object) -> int:
    """The smoothness of a built reference (a Sequence: its roughest item)."""
    items = getattr(reference, "items", None)
    if items is not None:
        return min(smooth_order(item) for item in items)
    inner = getattr(reference, "reference", None)  # a shaped reference is as smooth as its input
    if inner is not None:
        return smooth_order(inner)
    order = getattr(reference, "smooth_order", None)
    if order is not None:
        return order
    name = type(reference).__name__.lower()
    return SMOOTH_ORDER.get("scurve" if name == "scurve" else name, 0)


def derivatives(reference: object, t_s: float) -> tuple[float, float, float, float, float]:
    """(x, v, a, jerk, snap) of a PolynomialMove, a shaped one or a Sequence of them."""
    own = getattr(reference, "derivatives", None)
    if own is not None:
        return own(t_s)
    items = getattr(reference, "items", None)
    if items is not None:
        total = [0.0, 0.0, 0.0, 0.0, 0.0]
        for item in items:
            for n, value in enumerate(derivatives(item, t_s)):
                total[n] += value
        return (total[0], total[1], total[2], total[3], total[4])
    impulses = getattr(reference, "impulses", None)
    if impulses is not None:
        total = [0.0, 0.0, 0.0, 0.0, 0.0]
        for amplitude, delay_s in impulses:
            for n, value in enumerate(derivatives(reference.reference, t_s - delay_s)):
                total[n] += amplitude * value
        return (total[0], total[1], total[2], total[3], total[4])
    raise TypeError(f"{type(reference).__name__} has no derivatives beyond accel (smooth_order < 4)")


def check_smooth_enough(reference: object, needed_order: int, user: str) -> str | None:
    """None when the reference is smooth enough for `user`, else a sentence saying why not."""
    have = smooth_order(reference)
    if have >= needed_order:
        return None
    return (f"{user} needs a reference whose derivative {needed_order} is bounded (snap for eq. (9)); "
            f"this reference is smooth only to derivative {have}: use type 'polynomial'")
