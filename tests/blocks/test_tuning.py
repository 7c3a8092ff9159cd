"""Symmetrical and modulus optimum against python-control margins and damping."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from runtime.design.tuning import modulus_optimum, small_time_constant_s, symmetrical_optimum, symmetrical_optimum_phase_margin_deg
from runtime.config.load import load_rig

J = 2.7846e-4 + 1.0817e-3


@pytest.mark.parametrize("a", [2.0, 3.0, 4.0])
def test_symmetrical_optimum_phase_margin_and_crossover(a: float) -> None:
    t_sigma = 0.0025
    g = symmetrical_optimum(J, t_sigma, a)
    s = control.tf("s")
    loop = (g.kp + g.ki / s) / (J * s) / (t_sigma * s + 1)
    _, pm, _, wc = control.margin(loop)
    assert pm == pytest.approx(symmetrical_optimum_phase_margin_deg(a), abs=1e-6)
    assert wc == pytest.approx(1.0 / (a * t_sigma), rel=1e-6)
    assert symmetrical_optimum_phase_margin_deg(2.0) == pytest.approx(math.degrees(math.atan(0.75)))


def test_modulus_optimum_gives_damping_one_over_sqrt_two() -> None:
    k, t1, t_sigma = 2047.0, 0.57, 0.0025
    g = modulus_optimum(k, t1, t_sigma)
    s = control.tf("s")
    closed = control.feedback((g.kp + g.ki / s) * k / (t1 * s + 1) / (t_sigma * s + 1), 1)
    _, zeta, _ = control.damp(control.minreal(closed, verbose=False), doprint=False)
    assert np.min(zeta) == pytest.approx(1 / math.sqrt(2), rel=1e-6)


def test_small_time_constant_of_the_rig() -> None:
    plant = load_rig("sim-paper")[0].plant
    assert small_time_constant_s(plant, 0.001) == pytest.approx(0.0012 + 0.00075 + 0.0005)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="a > 1"):
        symmetrical_optimum(J, 0.002, 1.0)
    with pytest.raises(ValueError, match="gain"):
        modulus_optimum(0.0, 0.5, 0.002)
