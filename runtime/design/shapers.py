"""Zero-vibration input shapers of equation (10): S3(s) = sum_i A_i exp(-d_i s).

A shaper is a list of impulses (A_i, d_i), sum A_i = 1, designed from the frequency w
[rad/s] and damping xi of the mode it must not excite (Singhose, 2009):

    K = exp(-xi pi / sqrt(1 - xi^2)),  Td = 2 pi / (w sqrt(1 - xi^2))  (damped period)
    ZV  : A = [1, K] / (1 + K),                    d = [0, Td/2]
    ZVD : A = [1, 2K, K^2] / (1 + K)^2,            d = [0, Td/2, Td]
    EI  : A = [(1+V)/4, (1-V)/2, (1+V)/4],         d = [0, Td/2, Td]   (V: tolerated vibration)

EI uses the undamped amplitudes on the damped period, a good approximation for the light
damping of a flexible mode (xi < 0.1); `residual_vibration` gives the exact curve.

Build time: the impulses; runtime.blocks.shapers applies them per cycle.
"""

from __future__ import annotations

import math

import numpy as np

from runtime.blocks.shapers import Impulses
from runtime.config.load import Experiment
from runtime.design.models import design_plant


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


def shaper_impulses(experiment: Experiment) -> Impulses:
    """The preset's shaper, designed on its given mode or on the closed loop's flexible mode."""
    from runtime.design.loopmodel import flexible_mode, loop_spec  # python-control: build time only

    spec, rig = experiment.preset.shaper, experiment.rig
    if spec.frequency_hz is not None:
        w, damping = 2.0 * math.pi * spec.frequency_hz, spec.damping or 0.0
    else:
        plant = design_plant(spec.model, rig, experiment.preset_path)
        w, damping = flexible_mode(plant, loop_spec(experiment.preset, rig.period_s), rig.period_s)
    return design(spec.type, w * (1.0 + spec.frequency_error), damping, spec.tolerance)
