"""Coulomb friction that sticks (issue 14): with the drives off, a mass held by a torque below
the breakaway level stays at rest; above it, it moves; and the friction never exceeds its level.

The rig is sim-paper-real (every non-ideality on): its load imbalance 0.004*sin(load angle)
N*m holds the load at 1 rad with 0.0034 N*m, below the 0.007 N*m of Coulomb friction of the
motor (0.004) and the load (0.003) that the shaft ties together.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from runtime.backends.base import Sensors
from runtime.backends.sim import SimBackend
from runtime.config.schema import Rig

PRESETS = Path(__file__).resolve().parents[2] / "presets"
TEN_SECONDS = 10_000  # cycles at the rig's 1 kHz
CREEP_BOUND_RAD = 1e-3  # the old smoothed friction crept 1.77 rad in these 10 s


def real_rig(imbalance_nm: float | None = None) -> Rig:
    data = yaml.safe_load((PRESETS / "rigs" / "sim-paper-real.yaml").read_text())
    if imbalance_nm is not None:
        data["sim"]["load_imbalance"] = {"amplitude_nm": imbalance_nm}
    return Rig.model_validate(data)


def coast_from(rig: Rig, angle_rad: float, cycles: int) -> np.ndarray:
    """Drives off, the plant released at rest at `angle_rad` (shaft untwisted); the true load
    angle (the plant's state, not the quantised reading) after each cycle."""
    backend = SimBackend(rig)
    backend.open()
    backend.plant.reset(angle_rad, angle_rad)
    s, angles = Sensors(), []
    for _ in range(cycles):
        backend.read(s)
        backend.write(0.0, 0.0)  # ignored: the drives are off; friction, cogging, imbalance act
        angles.append(backend.plant.load_position_rad)
    backend.close()
    return np.array(angles)


def test_imbalance_below_breakaway_holds_the_load_at_rest():
    rig = real_rig()
    friction = rig.sim.coulomb_friction
    holding_nm = rig.sim.load_imbalance.amplitude_nm * math.sin(1.0)
    assert holding_nm == pytest.approx(0.0034, abs=1e-4)
    assert holding_nm < friction.motor_nm + friction.load_nm
    angles = coast_from(rig, 1.0, TEN_SECONDS)
    assert np.abs(angles - 1.0).max() < CREEP_BOUND_RAD


def test_imbalance_above_breakaway_moves_the_load():
    rig = real_rig(imbalance_nm=0.02)  # 0.0168 N*m at 1 rad, over twice the 0.007 N*m
    angles = coast_from(rig, 1.0, 2000)
    assert angles.max() > 1.5  # +A*sin(angle) pushes it towards its stable rest at pi


@pytest.mark.parametrize("side", ["motor", "load"])
def test_a_held_mass_breaks_away_at_the_level(side):
    """A constant external torque on one mass, the other free of friction: at 0.9 of the
    level it stays, at 1.1 it accelerates."""
    data = yaml.safe_load((PRESETS / "rigs" / "sim-paper.yaml").read_text())
    level_nm = 0.01
    data["sim"] = {"coulomb_friction": {f"{side}_nm": level_nm}}
    rig = Rig.model_validate(data)
    moved = []
    for share in (0.9, 1.1):
        backend = SimBackend(rig)
        backend.open()
        backend.set_external_torque(*((share * level_nm, 0.0) if side == "motor" else (0.0, share * level_nm)))
        for _ in range(1000):
            backend.write(0.0, 0.0)
        moved.append(backend.plant.motor_position_rad + backend.plant.load_position_rad)
    assert abs(moved[0]) < 1e-9 and moved[1] > 1e-3
