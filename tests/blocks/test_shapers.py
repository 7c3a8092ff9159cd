"""Zero-vibration shapers of eq. (10): analytic residual vibration, robustness, realisations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from runtime.blocks.references import Step, Trapezoid
from runtime.blocks.shapers import InputShaper, ShapedReference
from runtime.design.shapers import design, ei, residual_vibration, zv, zvd

W, XI = 272.0, 0.063


@pytest.mark.parametrize("kind", ["zv", "zvd", "ei"])
def test_amplitudes_sum_to_one(kind: str) -> None:
    assert sum(a for a, _ in design(kind, W, XI)) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("shaper", [zv, zvd])
@pytest.mark.parametrize("xi", [0.0, 0.02, 0.063, 0.2])
def test_zv_and_zvd_leave_no_vibration_at_the_design_point(shaper, xi: float) -> None:
    assert residual_vibration(shaper(W, xi), W, xi) == pytest.approx(0.0, abs=1e-12)


def test_zvd_has_zero_slope_and_ei_leaves_its_tolerance_undamped() -> None:
    h = 1e-3 * W
    slope = (residual_vibration(zvd(W, 0.0), W + h, 0.0) - residual_vibration(zvd(W, 0.0), W - h, 0.0)) / (2 * h)
    assert abs(slope) < 1e-6
    assert residual_vibration(ei(W, 0.0, 0.05), W, 0.0) == pytest.approx(0.05, abs=1e-12)


def test_robustness_order_with_a_20_percent_frequency_error() -> None:
    """The textbook ranking: at +-20 % error ZV leaves the most vibration."""
    for actual in (0.8 * W, 1.2 * W):
        v_zv = residual_vibration(zv(W, XI), actual, XI)
        assert residual_vibration(zvd(W, XI), actual, XI) < v_zv
        assert residual_vibration(ei(W, XI), actual, XI) < v_zv


def test_zv_delay_is_half_the_damped_period() -> None:
    (_, d0), (_, d1) = zv(W, XI)
    assert d0 == 0.0 and d1 == pytest.approx(math.pi / (W * math.sqrt(1 - XI * XI)))


def test_shaped_reference_is_the_weighted_sum_of_delayed_copies() -> None:
    ref = Trapezoid(2.0, 20.0, 200.0, at_s=0.1)
    impulses = zvd(W, XI)
    shaped = ShapedReference(ref, impulses)
    for t in np.linspace(0.0, 0.5, 37):
        expected = sum(a * np.array(ref.at(t - d)) for a, d in impulses)
        np.testing.assert_allclose(shaped.at(float(t)), expected, atol=1e-12)
    assert shaped.at(shaped.end_s) == pytest.approx((2.0, 0.0, 0.0))


def test_input_shaper_on_samples_matches_the_exact_shift_on_a_step() -> None:
    dt = 0.001
    impulses = ((0.5, 0.0), (0.5, 0.0025))  # 2.5 samples: linear interpolation between samples
    block = InputShaper(impulses, dt)
    out = [block.update(1.0) for _ in range(6)]
    # y[k] = x[k]/2 + (x[k-2] + x[k-3])/4 for the unit step from k = 0
    np.testing.assert_allclose(out, [0.5, 0.5, 0.75, 1.0, 1.0, 1.0])
    block.reset(3.0)
    assert block.update(3.0) == pytest.approx(3.0)


def test_shaped_reference_refuses_gain_other_than_one() -> None:
    with pytest.raises(ValueError, match="sum to 1"):
        ShapedReference(Step(1.0), ((0.5, 0.0), (0.6, 0.01)))
