"""The H-infinity / H2 synthesis against python-control's own norms, its discrete closed
loop on the simulator's exact plant, and the per-cycle state-space update against
python-control's simulation of the same discrete controller (its anti-windup:
test_robust_antiwindup.py)."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.linalg import solve_continuous_lyapunov

from runtime.design.robust import (RobustDesignError, RobustWeights, state_space_controller, discrete_closed_loop_poles,
                                   drop_fast_modes, generalised_plant, synthesise)
from runtime.config.load import load_rig

DT = 0.001
PLANT = load_rig("sim-paper")[0].plant


@pytest.fixture(scope="module")
def hinf():
    return synthesise(PLANT, DT, RobustWeights(), "hinf")


@pytest.fixture(scope="module")
def h2():
    return synthesise(PLANT, DT, RobustWeights(), "h2")


def test_generalised_plant_has_the_mixed_sensitivity_signals() -> None:
    p = generalised_plant(PLANT, DT, RobustWeights())
    assert (p.ninputs, p.noutputs) == (3, 4)  # (r, load torque, u) -> (W1 e, W2 u, q th, e)
    # from r to e at DC: 1 (the plant does not feed r through); from r to z1 at DC: W1(0) = 1/A
    dc = p.dcgain() if np.all(np.abs(p.poles()) > 1e-9) else None
    assert dc is None or dc[3, 0] == pytest.approx(1.0)


@pytest.mark.parametrize("weights", [RobustWeights(), RobustWeights(bandwidth_rad_s=60.0),
                                     RobustWeights(q_twist=100.0, control_gain_max=0.1)])
def test_hinf_norm_is_the_closed_loop_linf_norm_and_the_loop_is_stable(weights: RobustWeights) -> None:
    design = synthesise(PLANT, DT, weights, "hinf")
    p = generalised_plant(PLANT, DT, weights)
    k, _, gamma, _ = control.hinfsyn(p, 1, 1)  # before the fast mode is residualised
    closed = p.lft(k, 1, 1)
    assert np.max(closed.poles().real) < 0.0
    assert design.norm == pytest.approx(gamma)
    assert control.linfnorm(closed)[0] == pytest.approx(design.norm, rel=1e-2)  # achieved = reported
    assert np.max(np.abs(discrete_closed_loop_poles(PLANT, design))) < 1.0  # on the exact discrete plant


def test_h2_norm_is_the_gramian_norm_of_the_closed_loop(h2) -> None:
    p = generalised_plant(PLANT, DT, RobustWeights(), strictly_proper=True)
    closed = p.lft(control.h2syn(p, 1, 1), 1, 1)
    assert np.allclose(closed.D, 0.0)  # finite H2 norm: no direct path from w to z
    gramian = solve_continuous_lyapunov(closed.A, -closed.B @ closed.B.T)
    assert h2.norm == pytest.approx(float(np.sqrt(np.trace(closed.C @ gramian @ closed.C.T))), rel=1e-6)
    assert np.max(np.abs(discrete_closed_loop_poles(PLANT, h2))) < 1.0


def test_weights_that_cannot_be_trusted_are_refused_with_what_to_change() -> None:
    with pytest.raises(RobustDesignError, match="load_torque_nm"):
        synthesise(PLANT, DT, RobustWeights(load_torque_nm=0.2, bandwidth_rad_s=60.0), "hinf")  # gamma 1.2, achieved 33


def test_fast_modes_are_residualised_keeping_the_dc_gain(hinf) -> None:
    k, _, _, _ = control.hinfsyn(generalised_plant(PLANT, DT, RobustWeights()), 1, 1)
    assert np.max(np.abs(k.poles())) > 1e8  # the near-infinite pole of the biproper W2
    reduced = drop_fast_modes(k, 10.0 / DT)
    assert reduced.nstates == k.nstates - 1 and np.max(np.abs(reduced.poles())) < 10.0 / DT
    w = np.array([1.0, 10.0, 100.0])
    np.testing.assert_allclose(reduced(1j * w), k(1j * w), rtol=1e-3)  # nothing changes in the band


def test_state_space_update_equals_python_control_simulation(hinf) -> None:
    rng = np.random.default_rng(7)
    error = 0.01 * rng.standard_normal(400)  # small: never clamped
    expected = control.forced_response(hinf.discrete, inputs=error).outputs
    block = state_space_controller(hinf, limit_nm=1e3)
    got = np.array([block.update(float(e)) for e in error])
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)


def test_clamped_output_is_the_limit_and_reset_zeroes_the_state(hinf) -> None:
    # the anti-windup itself: tests/blocks/test_robust_antiwindup.py
    block = state_space_controller(hinf, limit_nm=0.01)
    assert block.update(100.0) == 0.01 and block.update(-100.0) == -0.01
    assert any(v != 0.0 for v in block._x)  # clamped, the state still moves (it follows the applied torque)
    block.reset()
    assert block.output == 0.0 and all(v == 0.0 for v in block._x)


def test_one_synthesis_per_design_inputs_in_a_process() -> None:
    """design_robust keeps a synthesis for the same plant, period, weights and method: a run
    asks for it from the controller, the lesson and the analysis; any change of its inputs
    synthesises anew."""
    from runtime.design.robust import design_robust
    from runtime.presets import load_preset

    first = design_robust(load_preset("hinf-mixed", sides=False))
    assert design_robust(load_preset("hinf-mixed", sides=False)) is first
    for override in ("robust.bandwidth_rad_s=25", "robust.type=h2", "robust.peak_sensitivity=1.8"):
        other = design_robust(load_preset("hinf-mixed", overrides=(override,), sides=False))
        assert other is not first, override
        at = np.exp(1j * np.array([0.01, 0.1, 1.0]))  # the controllers' responses on the unit circle
        assert not np.allclose(other.discrete(at), first.discrete(at), rtol=1e-3), override
