"""The reduced-order observer against python-control's dlqe and against its own error
dynamics e2[k+1] = (A22 - Lr A12) e2[k], on the exact discrete design model."""

from __future__ import annotations

import control
import numpy as np
import pytest

from runtime.design.reducedobserver import (reduced_observer_state_feedback, partition, reduced_closed_loop_poles,
                                            reduced_estimator_poles, reduced_gain)
from runtime.design.statefeedback import design_model, lqr_gain, regulator_model
from runtime.config.load import load_rig

DT = 0.001
PLANT = load_rig("sim-paper")[0].plant
MODEL = design_model(PLANT, DT)
NOISE = (0.1, 9.07e-5, 1.0)  # torque [N*m], encoder [rad], load-torque walk [N*m per period]


def _k() -> np.ndarray:
    ac, bc = regulator_model(MODEL)
    return lqr_gain(ac, bc, np.diag([1e6, 1.0, 1.0, 0.0, 0.0, 1e5]), 1.0)


@pytest.mark.parametrize("noise", [NOISE, (1.0, 9.07e-5, 0.1), (0.01, 1e-3, 1.0)])
def test_reduced_gain_is_python_control_dlqe_of_the_reduced_pair(noise: tuple[float, float, float]) -> None:
    _, a12, _, a22, _, _ = partition(MODEL)
    g = np.zeros((6, 8))
    g[3, 0] = g[5, 1] = 1.0
    g[:, 2:] = np.eye(6)  # the tiny regularisation of reduced_gain
    qn = np.diag([noise[0] ** 2, noise[2] ** 2] + [1e-14] * 6)
    l_control, _, poles = control.dlqe(a22, g, a12, qn, np.array([[2.0 * noise[1] ** 2]]))
    lr = reduced_gain(MODEL, *noise)
    np.testing.assert_allclose(lr, l_control, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(np.sort_complex(reduced_estimator_poles(MODEL, lr)), np.sort_complex(poles),
                               rtol=1e-6, atol=1e-9)
    assert np.max(np.abs(poles)) < 1.0


def test_estimate_error_follows_the_reduced_error_dynamics_and_y_is_used_as_measured() -> None:
    lr = reduced_gain(MODEL, *NOISE)
    _, a12, _, a22, _, _ = partition(MODEL)
    f = a22 - lr @ a12
    block = reduced_observer_state_feedback(MODEL, _k(), lr, limit_nm=1e3)
    x = np.array([0.2, 0.003, 5.0, 4.0, 0.01, 0.0, 0.02])  # the plant not at rest, the observer at rest
    block.reset(float(x[0]))
    error = -x[1:].copy()  # x2^ - x2 at k = 0
    for step in range(300):
        u = block.update(1.0, float(x[0]))
        estimate = np.array(block.estimate)
        assert estimate[0] == x[0]  # the measured state is not estimated
        np.testing.assert_allclose(estimate[1:] - x[1:], error, rtol=1e-7, atol=1e-10)
        x = MODEL.a @ x + MODEL.b[:, 0] * u
        error = f @ error
    assert np.max(np.abs(error)) < 1e-6  # and it has converged


def test_closed_loop_with_reduced_observer_keeps_the_lqr_damping() -> None:
    lr = reduced_gain(MODEL, *NOISE)
    poles = reduced_closed_loop_poles(MODEL, _k(), lr)
    assert len(poles) == 12 and np.max(np.abs(poles)) < 1.0
    finite = poles[np.abs(poles) > 1e-12]  # z = 0: the delay's states, infinitely fast
    s = np.log(finite.astype(complex)) / DT
    assert min(-p.real / abs(p) for p in s if p.imag > 1e-9) >= 0.5
