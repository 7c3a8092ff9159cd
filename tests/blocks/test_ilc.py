"""Iterative learning: the update laws against hand-computed results."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.blocks.ilc import IterativeLearning, trial_rms_improvement

DT = 0.001


def _run_trial(ilc: IterativeLearning, error: np.ndarray) -> None:
    for k, e in enumerate(error):
        ilc.record(k, float(e))
    ilc.learn()


def test_pd_law_with_lead() -> None:
    ilc = IterativeLearning("pd", 50, DT, kp=2.0, kd=0.01, lead=3)
    e = np.sin(np.arange(50) * 0.2)
    _run_trial(ilc, e)
    shifted = np.concatenate([e[3:], np.zeros(3)])
    expected = 2.0 * shifted + 0.01 * np.diff(shifted, prepend=shifted[0]) / DT
    np.testing.assert_allclose(ilc.table, expected, atol=1e-12)
    assert ilc.trial_rms == [pytest.approx(np.sqrt(np.mean(e * e)))]


def test_model_based_inverse_of_a_static_gain_converges_in_one_trial() -> None:
    """T = 0.5 at every frequency: the step is e / 0.5, which would cancel the error at once."""
    n = 64
    ilc = IterativeLearning("model", n, DT, sensitivity=np.full(n + 1, 0.5))
    e = np.random.default_rng(0).standard_normal(n)
    _run_trial(ilc, e)
    np.testing.assert_allclose(ilc.table, 2.0 * e, atol=1e-12)


def test_q_filter_stops_learning_above_its_cutoff() -> None:
    ilc = IterativeLearning("pd", 1000, DT, kp=1.0, q_cutoff_hz=10.0)
    t = np.arange(1000) * DT
    _run_trial(ilc, np.sin(2 * np.pi * 2.0 * t) + np.sin(2 * np.pi * 200.0 * t))
    spectrum = np.abs(np.fft.rfft(ilc.table)) / 500
    freqs = np.fft.rfftfreq(1000, DT)
    assert spectrum[freqs == 2.0][0] == pytest.approx(1.0, rel=0.02)
    assert spectrum[freqs == 200.0][0] < 1e-3  # 4th order twice (forward and back); edges aside


def test_table_is_updated_in_place_and_read_outside_the_trial_as_zero() -> None:
    ilc = IterativeLearning("pd", 10, DT, kp=1.0)
    table = ilc.table
    _run_trial(ilc, np.ones(10))
    assert ilc.table is table and ilc.torque_at(3) == 1.0 and ilc.torque_at(10) == 0.0 and ilc.torque_at(-1) == 0.0
    assert trial_rms_improvement([1.0, 0.01]) == pytest.approx(100.0)


def test_bad_settings() -> None:
    with pytest.raises(ValueError, match="pd or model"):
        IterativeLearning("p", 10, DT)
    with pytest.raises(ValueError, match="sensitivity|response"):
        IterativeLearning("model", 10, DT)
    with pytest.raises(ValueError, match="q_cutoff_hz"):
        IterativeLearning("pd", 10, DT, q_cutoff_hz=600.0)
