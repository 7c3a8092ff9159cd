"""The snap-smooth polynomial move and the model-inverse feedforward of eq. (9)."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.backends.sim_plant import TwoMassPlant
from runtime.design.feedforward import model_inverse_feedforward
from runtime.blocks.profiles import PolynomialMove, check_smooth_enough, derivatives, smooth_order
from runtime.blocks.references import SCurve, Sequence, Step, Trapezoid
from runtime.config.load import load_rig


def test_polynomial_move_is_rest_to_rest_to_the_snap() -> None:
    move = PolynomialMove(3.0, 0.3, at_s=0.1)
    assert move.derivatives(0.1) == pytest.approx((0.0, 0.0, 0.0, 0.0, 0.0), abs=1e-9)
    end = move.derivatives(0.4 - 1e-12)
    assert end == pytest.approx((3.0, 0.0, 0.0, 0.0, 0.0), abs=1e-4)  # snap: round-off of ~1e6-sized terms
    assert move.derivatives(0.25)[1] == pytest.approx(2.4609375 * 3.0 / 0.3)  # peak rate at mid-move


def test_polynomial_derivatives_are_the_derivatives() -> None:
    move = PolynomialMove(-2.0, 0.5)
    h = 1e-6
    for t in (0.05, 0.17, 0.31, 0.44):
        d = move.derivatives(t)
        for n in range(4):
            slope = (move.derivatives(t + h)[n] - move.derivatives(t - h)[n]) / (2 * h)
            assert slope == pytest.approx(d[n + 1], rel=1e-5, abs=1e-6)


def test_smoothness_orders_and_the_check() -> None:
    assert smooth_order(Step(1.0)) == 0
    assert smooth_order(Trapezoid(1.0, 1.0, 1.0)) == 2
    assert smooth_order(SCurve(1.0, 1.0, 1.0, 1.0)) == 3
    assert smooth_order(Sequence([PolynomialMove(1.0, 1.0), SCurve(1.0, 1.0, 1.0, 1.0)])) == 3
    assert check_smooth_enough(PolynomialMove(1.0, 1.0), 4, "ff") is None
    assert "snap" in check_smooth_enough(SCurve(1.0, 1.0, 1.0, 1.0), 4, "ff")


def test_coefficients_of_eq_9() -> None:
    plant = load_rig("sim-paper")[0].plant
    c1, c2 = model_inverse_feedforward(plant, 0.0).coefficients
    im, il, k = plant.motor_inertia_kg_m2, plant.load_inertia_kg_m2, plant.shaft_stiffness_nm_per_rad
    assert c1 == pytest.approx(im * il / k) and c2 == pytest.approx(im + il)


def test_feedforward_alone_moves_the_ideal_plant_along_the_profile() -> None:
    """Open loop on the simulator's exact plant without lag and delay (and b as small as
    the rig's): the load follows the move to a small fraction of its distance."""
    plant = load_rig("sim-paper")[0].plant.model_copy(update={"current_loop_lag_s": 0.0, "network_delay_s": 0.0,
                                                              "shaft_damping_nm_s_per_rad": 0.0})
    dt = 1e-4
    sim = TwoMassPlant(plant, dt)
    ff = model_inverse_feedforward(plant, lead_s=0.5 * dt)  # the zero-order hold's half period
    move = PolynomialMove(3.0, 0.3)
    errors = []
    for k in range(4000):
        t = k * dt
        errors.append(derivatives(move, t)[0] - sim.load_position_rad)
        sim.step(ff.update(move, t), 0.0)
    assert np.max(np.abs(errors)) < 1e-3 * 3.0
