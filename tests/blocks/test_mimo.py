"""The modal two-motor controller: the split does not twist the shaft, the twist term damps it."""

from __future__ import annotations

import pytest

from runtime.backends.sim_plant import TwoMassPlant
from runtime.blocks.mimo import ModalTwoMotor
from runtime.blocks.pid import Pid
from runtime.config.load import load_rig

PLANT = load_rig("sim-paper")[0].plant.model_copy(update={"current_loop_lag_s": 0.0, "network_delay_s": 0.0,
                                                          "motor_viscous_friction_nm_s_per_rad": 0.0,
                                                          "load_viscous_friction_nm_s_per_rad": 0.0})


def _controller(c: float) -> ModalTwoMotor:
    pid = Pid(0.04, 0.0, 0.0, 1e-4, 0.0005, 10.0)
    return ModalTwoMotor(pid, PLANT.motor_inertia_kg_m2, PLANT.load_inertia_kg_m2, c, limit_nm=10.0)


def test_torques_split_by_inertia_and_twist_term_is_opposite() -> None:
    m = _controller(0.1)
    m.load_velocity = 1.0
    tm = m.update(5.0, 3.0)
    share_m = PLANT.motor_inertia_kg_m2 / (PLANT.motor_inertia_kg_m2 + PLANT.load_inertia_kg_m2)
    rigid = share_m * 3.0 + (1 - share_m) * 1.0
    total = 0.04 * (5.0 - rigid)
    assert tm == pytest.approx(share_m * total - 0.1 * 2.0)
    assert m.load_torque_nm == pytest.approx((1 - share_m) * total + 0.1 * 2.0)


def test_rigid_split_does_not_twist_the_ideal_shaft() -> None:
    """Without lag, delay and friction, the inertia-proportional split accelerates both
    masses alike: the twist stays at zero to round-off."""
    m = _controller(0.0)
    sim = TwoMassPlant(PLANT, 1e-4)
    peak = 0.0
    for _ in range(3000):
        m.load_velocity = sim.load_velocity_rad_s
        tm = m.update(10.0, sim.motor_velocity_rad_s)
        sim.step(tm, m.load_torque_nm)
        peak = max(peak, abs(sim.twist_rad))
    assert sim.motor_velocity_rad_s > 5.0 and peak < 1e-9
