"""LowPass1 / LowPass2 / make_filter against analytic and python-control results."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from runtime.blocks.filters import LowPass1, LowPass2, Passthrough
from runtime.design.preset_blocks import make_filter
from runtime.config import schema


def run(block: LowPass1 | LowPass2, inputs: np.ndarray) -> np.ndarray:
    return np.array([block.update(float(x)) for x in inputs])


def measured_gain(
    block: LowPass1 | LowPass2, freq_hz: float, dt_s: float, settle_s: float
) -> complex:
    """Complex steady-state gain from a simulated sine: fit y = A sin + B cos, G = A + jB."""
    n_settle, n_fit = int(settle_s / dt_s), 4000
    t = np.arange(n_settle + n_fit) * dt_s
    w = 2.0 * math.pi * freq_hz
    y = run(block, np.sin(w * t))[n_settle:]
    basis = np.column_stack([np.sin(w * t[n_settle:]), np.cos(w * t[n_settle:])])
    (a, b), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return complex(a, b)


def continuous_lowpass2_step(t: np.ndarray, w0: float, zeta: float) -> np.ndarray:
    """Step response of w0^2/(s^2 + 2 zeta w0 s + w0^2), zeta != 1, from its two poles."""
    root = np.sqrt(complex(zeta * zeta - 1.0))
    p1, p2 = w0 * (-zeta + root), w0 * (-zeta - root)
    return np.real(1.0 + (p2 * np.exp(p1 * t) - p1 * np.exp(p2 * t)) / (p1 - p2))


# ---------------------------------------------------------------- LowPass1


@pytest.mark.parametrize("dt_s", [1e-4, 1e-3])
@pytest.mark.parametrize("cutoff_hz", [1.0, 30.0, 300.0, 5000.0])
def test_lowpass1_step_is_the_continuous_response_sampled(cutoff_hz: float, dt_s: float) -> None:
    n = np.arange(1, 2001)
    y = run(LowPass1(cutoff_hz, dt_s), np.ones(n.size))
    assert_allclose(y, 1.0 - np.exp(-2.0 * math.pi * cutoff_hz * n * dt_s), rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize(
    ("cutoff_hz", "dt_s"), [(5.0, 1e-3), (50.0, 1e-3), (200.0, 1e-3), (1000.0, 1e-4)]
)
def test_lowpass1_frequency_response_is_zoh_times_z(cutoff_hz: float, dt_s: float) -> None:
    # y[k] reacts to x[k]: H(z) = z * c2d(1/(tau s + 1), zoh), same magnitude as the ZOH model
    zoh = control.c2d(control.tf([1.0], [1.0 / (2 * math.pi * cutoff_hz), 1.0]), dt_s, "zoh")
    for freq_hz in (0.3 * cutoff_hz, cutoff_hz, 2.0 * cutoff_hz):
        if freq_hz >= 0.5 / dt_s:
            continue
        z = np.exp(1j * 2 * math.pi * freq_hz * dt_s)
        gain = measured_gain(LowPass1(cutoff_hz, dt_s), freq_hz, dt_s, settle_s=2.0)
        assert_allclose(gain, z * zoh(z), rtol=1e-9)


@pytest.mark.parametrize(("cutoff_hz", "dt_s"), [(5.0, 1e-3), (20.0, 1e-3), (100.0, 1e-4)])
def test_lowpass1_is_minus_3db_at_cutoff(cutoff_hz: float, dt_s: float) -> None:
    gain = measured_gain(LowPass1(cutoff_hz, dt_s), cutoff_hz, dt_s, settle_s=2.0)
    # discretisation moves |H(fc)| away from 1/sqrt(2) by O((2 pi fc dt)^2): < 0.3 % here
    assert_allclose(abs(gain), 1.0 / math.sqrt(2.0), rtol=3e-3)


@pytest.mark.parametrize(
    "block", [LowPass1(40.0, 1e-3), LowPass2(40.0, 0.3, 1e-3), LowPass2(40.0, 2.0, 1e-3)]
)
def test_dc_gain_is_one(block: LowPass1 | LowPass2) -> None:
    assert_allclose(run(block, np.full(3000, -3.7))[-1], -3.7, rtol=1e-10)


@pytest.mark.parametrize(
    "block", [LowPass1(40.0, 1e-3), LowPass2(40.0, 0.3, 1e-3), LowPass2(2000.0, 0.7071, 1e-4)]
)
def test_reset_is_a_steady_state(block: LowPass1 | LowPass2) -> None:
    block.update(100.0)
    block.reset(2.5)
    assert_allclose(run(block, np.full(50, 2.5)), 2.5, rtol=1e-14)


# ---------------------------------------------------------------- LowPass2


def tustin_reference(cutoff_hz: float, zeta: float, dt_s: float) -> control.TransferFunction:
    w0 = 2.0 * math.pi * cutoff_hz
    continuous = control.tf([w0 * w0], [1.0, 2.0 * zeta * w0, w0 * w0])
    return control.c2d(continuous, dt_s, "tustin", prewarp_frequency=w0)


@pytest.mark.parametrize("zeta", [0.1, 0.7071, 1.5])
@pytest.mark.parametrize(("cutoff_hz", "dt_s"), [(20.0, 1e-3), (300.0, 1e-3), (2000.0, 1e-4)])
def test_lowpass2_step_matches_python_control_tustin(
    cutoff_hz: float, zeta: float, dt_s: float
) -> None:
    n = 1500
    expected = control.step_response(
        tustin_reference(cutoff_hz, zeta, dt_s), np.arange(n) * dt_s
    ).outputs
    assert_allclose(run(LowPass2(cutoff_hz, zeta, dt_s), np.ones(n)), expected, atol=1e-10)


@pytest.mark.parametrize("zeta", [0.3, 0.7071, 2.0])
@pytest.mark.parametrize(("cutoff_hz", "dt_s"), [(5.0, 1e-3), (20.0, 1e-3), (100.0, 1e-4)])
def test_lowpass2_step_is_close_to_the_continuous_response(
    cutoff_hz: float, zeta: float, dt_s: float
) -> None:
    t = np.arange(3000) * dt_s
    y = run(LowPass2(cutoff_hz, zeta, dt_s), np.ones(t.size))
    w0 = 2.0 * math.pi * cutoff_hz
    # trapezoidal integration sees the step half a sample early: against the continuous
    # response at t + dt/2 the error is O((w0 dt)^2) (measured ~0.12 (w0 dt)^2)
    assert_allclose(
        y, continuous_lowpass2_step(t + 0.5 * dt_s, w0, zeta), atol=0.2 * (w0 * dt_s) ** 2
    )
    # and unshifted it is O(w0 dt), the half-sample advance
    assert np.max(np.abs(y - continuous_lowpass2_step(t, w0, zeta))) < 0.4 * w0 * dt_s


@pytest.mark.parametrize("zeta", [0.1, 0.5, 0.7071, 1.0, 3.0])
@pytest.mark.parametrize(
    ("cutoff_hz", "dt_s"), [(20.0, 1e-3), (200.0, 1e-3), (400.0, 1e-3), (3000.0, 1e-4)]
)
def test_lowpass2_gain_at_cutoff_is_one_over_two_zeta(
    cutoff_hz: float, zeta: float, dt_s: float
) -> None:
    # prewarping makes it exact at fc: H(j w0) = 1/(2 j zeta), whatever fc*dt
    gain = measured_gain(LowPass2(cutoff_hz, zeta, dt_s), cutoff_hz, dt_s, settle_s=3.0)
    assert_allclose(gain, -1j / (2.0 * zeta), rtol=1e-8)
    z = np.exp(1j * 2 * math.pi * 0.5 * cutoff_hz * dt_s)
    half = measured_gain(LowPass2(cutoff_hz, zeta, dt_s), 0.5 * cutoff_hz, dt_s, settle_s=3.0)
    assert_allclose(half, tustin_reference(cutoff_hz, zeta, dt_s)(z), rtol=1e-8)


@pytest.mark.parametrize(("cutoff_hz", "dt_s"), [(500.0, 1e-3), (800.0, 1e-3), (5000.0, 1e-4)])
def test_lowpass2_refuses_a_cutoff_at_or_above_nyquist(cutoff_hz: float, dt_s: float) -> None:
    with pytest.raises(ValueError, match="Nyquist"):
        LowPass2(cutoff_hz, 0.7, dt_s)


@pytest.mark.parametrize(
    "bad", [dict(cutoff_hz=0.0), dict(cutoff_hz=math.nan), dict(dt_s=0.0), dict(dt_s=-1e-3)]
)
def test_filters_refuse_bad_parameters(bad: dict[str, float]) -> None:
    args = {"cutoff_hz": 10.0, "dt_s": 1e-3} | bad
    with pytest.raises(ValueError):
        LowPass1(**args)
    with pytest.raises(ValueError):
        LowPass2(damping=0.7, **args)


# ---------------------------------------------------------------- make_filter


def test_make_filter_builds_what_the_spec_names() -> None:
    lp1 = make_filter(schema.LowPass1(type="lowpass1", cutoff_hz=123.0), 1e-3)
    lp2 = make_filter(schema.LowPass2(type="lowpass2", cutoff_hz=77.0, damping=0.4), 1e-3)
    assert isinstance(lp1, LowPass1) and (lp1.cutoff_hz, lp1.dt_s) == (123.0, 1e-3)
    assert isinstance(lp2, LowPass2) and (lp2.cutoff_hz, lp2.damping, lp2.dt_s) == (77.0, 0.4, 1e-3)
    passthrough = make_filter(None, 1e-3)
    assert isinstance(passthrough, Passthrough)
    assert [passthrough.update(x) for x in (1.5, -2.0, 0.0)] == [1.5, -2.0, 0.0]
