"""EncoderVelocity against exact speeds, quantised encoders and resets."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from runtime.blocks.estimators import EncoderVelocity
from runtime.design.preset_blocks import make_velocity_estimator
from runtime.config import schema

COUNT_RAD = 2 * math.pi / 20000  # one encoder count of the bench (paper, section 2)


def run(estimator: EncoderVelocity, positions: np.ndarray) -> np.ndarray:
    return np.array([estimator.update(float(p)) for p in positions])


@pytest.mark.parametrize("dt_s", [1e-4, 1e-3])
@pytest.mark.parametrize("cutoff_hz", [50.0, 1000.0])
@pytest.mark.parametrize("speed_rad_s", [314.0, -3.0, 0.0])
def test_constant_speed_gives_the_exact_speed(
    speed_rad_s: float, cutoff_hz: float, dt_s: float
) -> None:
    start_rad, n = 12.5, 4000
    estimator = EncoderVelocity(cutoff_hz, dt_s)
    estimator.reset(start_rad)
    k = np.arange(1, n + 1)
    v = run(estimator, start_rad + speed_rad_s * k * dt_s)
    # the low-pass (exact ZOH) of a speed step: w (1 - exp(-2 pi fc t)), then w exactly
    assert_allclose(
        v, speed_rad_s * (1.0 - np.exp(-2 * math.pi * cutoff_hz * k * dt_s)), rtol=1e-7, atol=1e-9
    )
    assert_allclose(v[-1], speed_rad_s, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("cutoff_hz", [20.0, 100.0])
@pytest.mark.parametrize("speed_rad_s", [0.37, 5.0, -52.3])
def test_quantised_positions_give_the_right_mean(speed_rad_s: float, cutoff_hz: float) -> None:
    dt_s, n = 1e-3, 20000
    estimator = EncoderVelocity(cutoff_hz, dt_s)
    estimator.reset(0.0)
    t = np.arange(1, n + 1) * dt_s
    counts = np.floor(speed_rad_s * t / COUNT_RAD)  # what the encoder reports
    v = run(estimator, counts * COUNT_RAD)[2000:]  # settled
    # mean: the differences telescope, so it is off by at most one count over the window
    assert_allclose(
        np.mean(v), speed_rad_s, atol=2 * COUNT_RAD / (t[-1] - t[2000]) + 1e-3 * abs(speed_rad_s)
    )
    raw = np.diff(counts * COUNT_RAD) / dt_s
    assert np.std(v) < 0.5 * np.std(raw[2000:])  # the filter does smooth the counts


def test_first_update_after_construction_gives_zero() -> None:
    estimator = EncoderVelocity(500.0, 1e-3)
    assert estimator.update(987.6) == 0.0  # no previous position: no spike from 0 to 987.6
    assert estimator.update(987.6) == 0.0


@pytest.mark.parametrize("jump_rad", [1e3, -4.2])
def test_reset_gives_no_spike(jump_rad: float) -> None:
    dt_s = 1e-3
    estimator = EncoderVelocity(500.0, dt_s)
    run(estimator, np.arange(100) * 0.01)  # moving at 10 rad/s
    estimator.reset(jump_rad)  # e.g. re-homed, or re-enabled after a stop elsewhere
    assert estimator.update(jump_rad) == 0.0
    stale = EncoderVelocity(500.0, dt_s)
    run(stale, np.arange(100) * 0.01)
    assert abs(stale.update(jump_rad)) > 100.0  # what a reset that kept the old position would show


def test_reset_with_a_known_speed_continues_smoothly() -> None:
    dt_s, speed = 1e-3, 20.0
    estimator = EncoderVelocity(200.0, dt_s)
    estimator.reset(5.0, velocity_rad_s=speed)
    assert_allclose(run(estimator, 5.0 + speed * np.arange(1, 50) * dt_s), speed, rtol=1e-9)


def test_make_velocity_estimator() -> None:
    built = make_velocity_estimator(schema.EncoderVelocity(type="encoder", cutoff_hz=250.0), 1e-3)
    assert isinstance(built, EncoderVelocity) and (built.cutoff_hz, built.dt_s) == (250.0, 1e-3)
    assert make_velocity_estimator(schema.DriveVelocity(type="drive"), 1e-3) is None


@pytest.mark.parametrize(("cutoff_hz", "dt_s"), [(0.0, 1e-3), (100.0, 0.0), (100.0, -1e-3)])
def test_refuses_bad_parameters(cutoff_hz: float, dt_s: float) -> None:
    with pytest.raises(ValueError):
        EncoderVelocity(cutoff_hz, dt_s)
