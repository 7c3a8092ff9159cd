"""The loop model against the simulator it describes, and the lessons' signal measures
against analytic signals."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from runtime.backends.sim_plant import TwoMassPlant
from runtime.blocks.filters import LowPass1
from runtime.config.load import load_rig
from runtime.course.lessons import decay_damping, dominant_frequency_rad_s, fit_damped_oscillation, highpass
from runtime.design.loopmodel import LoopSpec, closed_loop_poles, continuous_modes, flexible_mode, largest_stable_gain, plant_ss

DT = 0.001
PLANT = load_rig("sim-paper")[0].plant


def test_plant_model_equals_the_simulator_sample_for_sample() -> None:
    u = np.random.default_rng(3).uniform(-0.2, 0.2, 300)
    sim = TwoMassPlant(PLANT, DT)
    rows = []
    for value in u:
        rows.append((sim.motor_position_rad, sim.motor_velocity_rad_s, sim.load_position_rad, sim.load_velocity_rad_s))
        sim.step(float(value), 0.0)
    _, y = control.forced_response(plant_ss(PLANT, DT), T=np.arange(300) * DT, U=u)
    np.testing.assert_allclose(y.T, np.array(rows), rtol=1e-8, atol=1e-12)


def test_open_loop_modes_are_the_papers() -> None:
    """Without control (kp = ki = 0) the flexible mode is model (7)'s w_n = 263 rad/s, xi 0.02."""
    poles = closed_loop_poles(PLANT, LoopSpec(kp=0.0, ki=0.0), DT)
    modes = [m for m in continuous_modes(poles, DT) if 100 < m[0] < 1000]
    assert modes[0][0] == pytest.approx(263.0, rel=0.01)
    assert modes[0][1] == pytest.approx(0.02, rel=0.05)


def test_collocated_loop_is_stable_far_beyond_the_non_collocated_one() -> None:
    collocated = largest_stable_gain(PLANT, LoopSpec(kp=0.04, ki=0.3, torque_filter=LowPass1(500.0, DT)), DT)
    non = largest_stable_gain(PLANT, LoopSpec(kp=0.04, ki=0.3, feedback_side="load", torque_filter=LowPass1(500.0, DT)), DT)
    assert 0.1 < collocated < 0.5 and non < collocated / 5
    w, _ = flexible_mode(PLANT, LoopSpec(kp=0.2, ki=1.5), DT, near_rad_s=119.0)
    assert abs(w - 119.0) / 119.0 < 0.1  # high gain pulls the low mode towards the anti-resonance


def _damped(w_n: float, zeta: float, n: int = 600) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) * DT
    wd = w_n * math.sqrt(1 - zeta * zeta)
    return t, 0.3 + 0.01 * t + np.exp(-zeta * w_n * t) * np.sin(wd * t + 0.4)


@pytest.mark.parametrize("w_n, zeta", [(119.0, 0.05), (272.0, 0.0626), (111.0, 0.33)])
def test_damped_oscillation_fit_recovers_frequency_and_damping(w_n: float, zeta: float) -> None:
    t, x = _damped(w_n, zeta)
    w, z = fit_damped_oscillation(t, x, 40.0)
    assert w == pytest.approx(w_n, rel=1e-4) and z == pytest.approx(zeta, rel=1e-3)
    assert decay_damping(t, x, 40.0) == pytest.approx(zeta, rel=1e-3)


def test_dominant_frequency_and_highpass() -> None:
    t = np.arange(2000) * DT
    x = 5.0 * t + 2.0 * np.sin(6.0 * t) + 0.01 * np.sin(300.0 * t)
    assert dominant_frequency_rad_s(t, x, 100.0) == pytest.approx(300.0, rel=2e-3)
    y = highpass(t, x, 150.0)[200:-200]
    assert np.sqrt(np.mean(y * y)) == pytest.approx(0.01 / math.sqrt(2), rel=0.02)
