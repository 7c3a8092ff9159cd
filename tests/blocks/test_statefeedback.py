"""LQR, pole placement and the Kalman observer against python-control, the observer and
the disturbance observer against the simulator's exact plant."""

from __future__ import annotations

import control
import numpy as np
import pytest

from runtime.backends.sim_plant import TwoMassPlant
from runtime.blocks.dob import DisturbanceObserver
from runtime.design.statefeedback import (observer_state_feedback, design_model, kalman_gain, lqr_gain, place_gain,
                                          regulator_model)
from runtime.config.load import load_rig

DT = 0.001
PLANT = load_rig("sim-paper")[0].plant


def test_lqr_gain_equals_python_control_dlqr() -> None:
    ac, bc = regulator_model(design_model(PLANT, DT))
    q = np.diag([1e6, 1.0, 1.0, 0.0, 0.0, 1e5])
    k_control, _, _ = control.dlqr(ac, bc, q, np.eye(1))
    np.testing.assert_allclose(lqr_gain(ac, bc, q, 1.0), k_control, rtol=1e-6)


def test_pole_placement_puts_the_poles_where_asked() -> None:
    ac, bc = regulator_model(design_model(PLANT, DT))
    wanted = np.exp(DT * np.array([-100 + 100j, -100 - 100j, -300 + 200j, -300 - 200j, -500, -50]))
    k = place_gain(ac, bc, list(wanted))
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(ac - bc @ k)), np.sort_complex(wanted), atol=1e-8)


def test_kalman_gain_equals_python_control_dlqe_current_form() -> None:
    m = design_model(PLANT, DT)
    l = kalman_gain(m, 0.1, 9.07e-5, 1.0)
    g = np.zeros((7, 2))
    g[4, 0] = g[6, 1] = 1.0
    qn = np.diag([0.1**2, 1.0])
    # dlqe's L is the current-estimator gain P C' (C P C' + R)^-1 with P the a-priori covariance
    _, p, _ = control.dlqe(m.a, g, m.c, qn, np.array([[9.07e-5**2]]))
    l_control = p @ m.c.T @ np.linalg.inv(m.c @ p @ m.c.T + 9.07e-5**2)
    np.testing.assert_allclose(l, l_control, rtol=1e-3, atol=1e-9)


def test_observer_tracks_the_simulated_plant_from_the_encoder_alone() -> None:
    """Closed loop on the simulator: the estimated twist and load velocity converge to
    the true ones, and a load-torque step is estimated by the disturbance state."""
    m = design_model(PLANT, DT)
    ac, bc = regulator_model(m)
    k = lqr_gain(ac, bc, np.diag([1e6, 1.0, 1.0, 0.0, 0.0, 1e5]), 1.0)
    ctrl = observer_state_feedback(m, k, kalman_gain(m, 0.1, 9.07e-5, 1.0), 0.5)
    sim = TwoMassPlant(PLANT, DT)
    for n in range(1500):
        u = ctrl.update(5.0, sim.motor_position_rad)
        sim.step(u, 0.03 if n >= 700 else 0.0)
    est = ctrl.estimate
    assert est[1] == pytest.approx(sim.twist_rad, abs=2e-5)
    assert est[3] == pytest.approx(sim.load_velocity_rad_s, abs=1e-3)
    assert est[6] == pytest.approx(0.03, rel=0.05)
    assert sim.motor_velocity_rad_s == pytest.approx(5.0, abs=1e-3)  # integral action


def test_design_model_refuses_a_delay_of_whole_periods() -> None:
    with pytest.raises(ValueError, match="delay below one period"):
        design_model(PLANT.model_copy(update={"network_delay_s": 0.0025}), DT)


def test_dob_estimates_a_load_torque_on_the_plant() -> None:
    """No controller, a load torque of 0.02 N*m: the DOB's estimate converges to it and its
    compensation stops the acceleration (the rigid model holds at low frequency; viscous
    friction, which it does not model, is switched off)."""
    plant = PLANT.model_copy(update={"motor_viscous_friction_nm_s_per_rad": 0.0, "load_viscous_friction_nm_s_per_rad": 0.0})
    dob = DisturbanceObserver(plant.motor_inertia_kg_m2 + plant.load_inertia_kg_m2, 20.0, plant.current_loop_lag_s,
                              plant.network_delay_s, DT, limit_nm=1e9)
    sim = TwoMassPlant(plant, DT)
    speeds = []
    for _ in range(600):
        sim.step(dob.update(0.0, sim.motor_velocity_rad_s), 0.02)
        speeds.append(sim.load_velocity_rad_s)
    assert dob.estimate_nm == pytest.approx(0.02, rel=1e-3)
    assert abs(speeds[-1] - speeds[-100]) < 1e-3 * abs(speeds[-1])  # no more acceleration


def test_discrete_poles_from_frequency_and_damping() -> None:
    from runtime.config.schema import PoleSpec
    from runtime.design.statefeedback import discrete_poles

    poles = discrete_poles([PoleSpec(frequency_hz=10.0, damping=0.5), PoleSpec(frequency_hz=20.0, damping=0.7),
                            PoleSpec(frequency_hz=50.0, damping=1.0), PoleSpec(frequency_hz=80.0, damping=2.0)], DT)
    s = np.log(np.array(poles)) / DT
    assert len(poles) == 6
    assert abs(s[0]) == pytest.approx(2 * np.pi * 10.0) and -s[0].real / abs(s[0]) == pytest.approx(0.5)
    assert s[4] == pytest.approx(-2 * np.pi * 50.0)
    with pytest.raises(ValueError, match="6 regulator poles"):
        discrete_poles([PoleSpec(frequency_hz=10.0, damping=0.5)], DT)
