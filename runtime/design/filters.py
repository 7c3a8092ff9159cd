"""Notch and biquad filters of equation (8), usable as reference prefilter,
control-action filter or feedback filter (paper, Fig. 6 and section 4.3).

Continuous prototypes, both with unity DC gain:

    notch   S1(s) = (s^2 + 2 xi w s + w^2) / (s^2 + 2 xi_p w s + w^2)          eq. (8), xi_p = 1 there
    biquad  S2(s) = (wp^2/wz^2) (s^2 + 2 xi_z wz s + wz^2) / (s^2 + 2 xi_p wp s + wp^2)

The notch's depth at w is xi/xi_p; the biquad puts zeros on a plant's weakly damped
poles and its own poles where the designer wants them (e.g. on the plant's zeros).

Discretised by Tustin with prewarping at the numerator frequency, so that the discrete
filter has exactly the continuous gain at DC and at the frequency it cancels (the
notch depth is exact). The filter itself is runtime.blocks.biquad.Biquad.
"""

from __future__ import annotations

import math

from runtime.blocks.biquad import Biquad
from runtime.blocks.filters import check_period


def tustin_biquad(num: tuple[float, float, float], den: tuple[float, float, float],
                  prewarp_rad_s: float, dt_s: float) -> tuple[tuple[float, float, float], tuple[float, float]]:
    """Discrete (b, a) of (n2 s^2 + n1 s + n0)/(d2 s^2 + d1 s + d0) by Tustin, prewarped at
    `prewarp_rad_s` [rad/s]: s = (w/tan(w dt/2)) (z-1)/(z+1)."""
    check_period(dt_s)
    if not 0.0 < prewarp_rad_s < math.pi / dt_s:
        raise ValueError(f"prewarp frequency {prewarp_rad_s:g} rad/s must lie in (0, Nyquist {math.pi / dt_s:g} rad/s)")
    c = prewarp_rad_s / math.tan(0.5 * prewarp_rad_s * dt_s)
    c2 = c * c

    def expand(p: tuple[float, float, float]) -> tuple[float, float, float]:
        p2, p1, p0 = p  # p2 c^2 (z-1)^2 + p1 c (z-1)(z+1) + p0 (z+1)^2, in powers z^2, z, 1
        return (p2 * c2 + p1 * c + p0, -2.0 * p2 * c2 + 2.0 * p0, p2 * c2 - p1 * c + p0)

    n, d = expand(num), expand(den)
    return (n[0] / d[0], n[1] / d[0], n[2] / d[0]), (d[1] / d[0], d[2] / d[0])


def _check(name: str, value: float, low: float = 0.0) -> None:
    if not (math.isfinite(value) and value > low):
        raise ValueError(f"{name} must be finite and > {low:g}, got {value!r}")


def notch(frequency_hz: float, depth_damping: float, width_damping: float, dt_s: float) -> Biquad:
    """Eq. (8) S1: zeros at `frequency_hz` with damping `depth_damping` (xi), poles at the
    same frequency with `width_damping` (xi_p, 1 in the paper); depth at w = xi / xi_p."""
    _check("frequency_hz", frequency_hz)
    _check("width_damping", width_damping)
    if not (math.isfinite(depth_damping) and depth_damping >= 0.0):
        raise ValueError(f"depth_damping must be finite and >= 0, got {depth_damping!r}")
    w = 2.0 * math.pi * frequency_hz
    b, a = tustin_biquad((1.0, 2.0 * depth_damping * w, w * w), (1.0, 2.0 * width_damping * w, w * w), w, dt_s)
    return Biquad(b, a, dt_s)


def biquad(zero_hz: float, zero_damping: float, pole_hz: float, pole_damping: float, dt_s: float) -> Biquad:
    """Eq. (8) S2 with unity DC gain: zeros (wz, xi_z), poles (wp, xi_p), prewarped at wz."""
    _check("zero_frequency_hz", zero_hz)
    _check("pole_frequency_hz", pole_hz)
    _check("pole_damping", pole_damping)
    if not (math.isfinite(zero_damping) and zero_damping >= 0.0):
        raise ValueError(f"zero_damping must be finite and >= 0, got {zero_damping!r}")
    wz, wp = 2.0 * math.pi * zero_hz, 2.0 * math.pi * pole_hz
    g = wp * wp / (wz * wz)
    b, a = tustin_biquad((g, g * 2.0 * zero_damping * wz, g * wz * wz), (1.0, 2.0 * pole_damping * wp, wp * wp), wz, dt_s)
    return Biquad(b, a, dt_s)
