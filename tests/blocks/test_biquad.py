"""Notch and biquad of eq. (8) against python-control's own Tustin discretisation."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from runtime.blocks.biquad import Biquad
from runtime.design.filters import biquad, notch

DT = 0.001


def _response(block: Biquad, n: int, x: np.ndarray) -> np.ndarray:
    return np.array([block.update(float(v)) for v in x[:n]])


@pytest.mark.parametrize("f_hz, depth, width", [(41.86, 0.02, 1.0), (43.3, 0.0626, 1.0), (100.0, 0.0, 0.5)])
def test_notch_matches_python_control_tustin_with_prewarp(f_hz: float, depth: float, width: float) -> None:
    w = 2 * math.pi * f_hz
    continuous = control.tf([1, 2 * depth * w, w * w], [1, 2 * width * w, w * w])
    discrete = control.sample_system(continuous, DT, method="tustin", prewarp_frequency=w)
    x = np.random.default_rng(1).standard_normal(400)
    t, expected = control.forced_response(discrete, T=np.arange(400) * DT, U=x)
    np.testing.assert_allclose(_response(notch(f_hz, depth, width, DT), 400, x), expected, atol=1e-10)


def test_notch_depth_and_dc_gain_are_exact() -> None:
    f = notch(41.86, 0.02, 1.0, DT)
    w = 2 * math.pi * 41.86
    z = np.exp(1j * w * DT)
    h = (f.b0 * z**2 + f.b1 * z + f.b2) / (z**2 + f.a1 * z + f.a2)
    assert abs(h) == pytest.approx(0.02, rel=1e-9)  # depth xi/xi_p at the notch frequency
    assert f.dc_gain() == pytest.approx(1.0, abs=1e-12)


def test_biquad_has_unity_dc_gain_and_cancels_its_zero_frequency() -> None:
    b = biquad(41.86, 0.02, 18.94, 0.5, DT)
    assert b.dc_gain() == pytest.approx(1.0, abs=1e-12)
    wz, wp = 2 * math.pi * 41.86, 2 * math.pi * 18.94
    continuous = control.tf(np.array([1, 2 * 0.02 * wz, wz * wz]) * wp**2 / wz**2, [1, 2 * 0.5 * wp, wp * wp])
    discrete = control.sample_system(continuous, DT, method="tustin", prewarp_frequency=wz)
    mag = abs(discrete(np.exp(1j * wz * DT)))
    assert abs(b.b0 * np.exp(2j * wz * DT) + b.b1 * np.exp(1j * wz * DT) + b.b2) / abs(
        np.exp(2j * wz * DT) + b.a1 * np.exp(1j * wz * DT) + b.a2) == pytest.approx(mag, rel=1e-9)


def test_reset_is_a_steady_state() -> None:
    f = biquad(30.0, 0.1, 60.0, 0.7, DT)
    f.reset(2.5)
    for _ in range(5):
        assert f.update(2.5) == pytest.approx(2.5, abs=1e-12)


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="Nyquist"):
        notch(600.0, 0.02, 1.0, DT)
    with pytest.raises(ValueError, match="unstable"):
        Biquad((1.0, 0.0, 0.0), (0.0, 1.5), DT)
    with pytest.raises(ValueError, match="frequency_hz"):
        notch(-1.0, 0.02, 1.0, DT)
