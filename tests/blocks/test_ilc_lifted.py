"""Norm-optimal and basis-function ILC against their lifted-form results: G is the
convolution with the impulse response, the norm-optimal step is the minimiser of its cost,
and on an exact lifted plant the error norm never grows from trial to trial."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.signal import lfilter

from runtime.blocks.ilc import LiftedLearning
from runtime.design.ilc_lifted import (lifted_learning, impulse_response_from, learning_matrix, lifted_matrix,
                                       rbf_basis)

DT = 0.001
SAMPLES = 300
# a stand-in loop: a second-order reference response with a delay of two periods
LOOP = control.c2d(control.tf([60.0**2], [1.0, 2 * 0.6 * 60.0, 60.0**2]), DT) * control.tf([1.0], [1.0, 0.0, 0.0], DT)


def _impulse() -> np.ndarray:
    return control.impulse_response(LOOP, np.arange(SAMPLES) * DT).outputs * DT  # discrete: h[k] per unit pulse


def _run(block: LiftedLearning, reference: np.ndarray, trials: int) -> list[float]:
    """Trials on the exact lifted plant y = G (r + u), e = r - y."""
    g = lifted_matrix(_impulse(), SAMPLES)
    for _ in range(trials):
        y = g @ (reference + np.asarray(block.table))
        for k, e in enumerate(reference - y):
            block.record(k, float(e))
        block.learn()
    return block.trial_rms


def test_lifted_matrix_is_the_convolution_and_the_response_gives_the_impulse() -> None:
    h = _impulse()
    u = np.random.default_rng(3).standard_normal(SAMPLES)
    np.testing.assert_allclose(lifted_matrix(h, SAMPLES) @ u, lfilter(h, [1.0], u), atol=1e-12)
    w = 2.0 * np.pi * np.fft.rfftfreq(2 * SAMPLES, DT)
    response = np.asarray(LOOP(np.exp(1j * w * DT))).ravel()
    np.testing.assert_allclose(impulse_response_from(response, SAMPLES), h, atol=1e-6)


@pytest.mark.parametrize("weight", [1e-3, 1e-2, 1.0])
def test_norm_optimal_step_minimises_its_cost(weight: float) -> None:
    g = lifted_matrix(_impulse(), SAMPLES)
    e = np.sin(np.linspace(0.0, 3.0, SAMPLES))
    step = learning_matrix(g, weight) @ e
    w = weight * np.mean(np.diag(g.T @ g))

    def cost(du: np.ndarray) -> float:
        r = e - g @ du
        return float(r @ r + w * du @ du)

    gradient = -2.0 * g.T @ (e - g @ step) + 2.0 * w * step
    assert np.max(np.abs(gradient)) < 1e-8 * np.max(np.abs(g.T @ e))  # stationary ...
    rng = np.random.default_rng(1)
    assert all(cost(step) <= cost(step + 1e-3 * rng.standard_normal(SAMPLES)) for _ in range(5))  # ... a minimum


@pytest.mark.parametrize("kind", ["norm_optimal", "basis"])
def test_error_norm_never_grows_on_the_exact_plant(kind: str) -> None:
    t = np.arange(SAMPLES) * DT
    reference = np.sin(np.pi * t / t[-1]) ** 2  # a move out and back
    rms = _run(lifted_learning(kind, _impulse(), SAMPLES, DT, weight=1e-2, basis_count=40), reference, 15)
    assert all(b <= a * (1.0 + 1e-9) for a, b in zip(rms, rms[1:]))
    assert rms[-1] < rms[0] / 100.0


def test_basis_function_correction_lies_in_the_basis() -> None:
    block = lifted_learning("basis", _impulse(), SAMPLES, DT, basis_count=20)
    _run(block, np.sin(np.linspace(0.0, np.pi, SAMPLES)), 3)
    psi = rbf_basis(SAMPLES, 20)
    theta, *_ = np.linalg.lstsq(psi, np.asarray(block.table), rcond=None)
    np.testing.assert_allclose(psi @ theta, block.table, atol=1e-9 * np.max(np.abs(block.table)))


def test_bad_settings_are_refused_with_what_is_allowed() -> None:
    with pytest.raises(ValueError, match="norm_optimal or basis"):
        lifted_learning("pd", _impulse(), SAMPLES, DT)
    with pytest.raises(ValueError, match=r"basis_count must lie in \[2, 300\]"):
        lifted_learning("basis", _impulse(), SAMPLES, DT, basis_count=301)
