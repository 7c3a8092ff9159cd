"""The anti-windup of the synthesised controller (runtime.design.robust.StateSpaceController,
Hanus' conditioning in observer form): unclamped it is the linear controller, clamped its
state stays bounded and follows the applied torque, and on the simulator's exact discrete
plant it recovers from saturation better than the former state-hold."""

from __future__ import annotations

import control
import numpy as np
import pytest

from runtime.blocks.statespace import StateSpaceController
from runtime.design.robust import RobustWeights, anti_windup_gain, state_space_controller, synthesise
from runtime.config.load import load_rig
from runtime.design.loopmodel import plant_ss

RIG = load_rig("sim-paper")[0]
DT = RIG.period_s
PLANT = RIG.plant
LIMIT_NM = RIG.limits.torque_limit_nm  # 0.5 N*m


class StateHold:
    """The former block, for comparison: u = C x + D e clamped, the state held while clamped."""

    def __init__(self, design, limit_nm: float) -> None:
        k = design.discrete
        self.a, self.b, self.c, self.d = k.A, k.B.ravel(), k.C.ravel(), float(k.D[0, 0])
        self.x = np.zeros(k.nstates)
        self.limit = limit_nm

    def update(self, error: float) -> float:
        u = float(self.c @ self.x + self.d * error)
        if abs(u) > self.limit:
            return float(np.clip(u, -self.limit, self.limit))
        self.x = self.a @ self.x + self.b * error
        return u


@pytest.fixture(scope="module", params=["hinf", "h2"])
def design(request):
    return synthesise(PLANT, DT, RobustWeights(), request.param)


def matrices(design):
    k = design.discrete
    return k.A, k.B.ravel(), k.C.ravel(), float(k.D[0, 0])


def test_the_gain_makes_the_conditioned_state_matrix_stable_and_well_damped(design) -> None:
    a, b, c, d = matrices(design)
    gain = anti_windup_gain(a, b, c, d)
    assert np.max(np.abs(np.linalg.eigvals(a))) > 0.9999  # a near-integrator (hinf: an unstable pair too)
    poles = np.linalg.eigvals(a - np.outer(gain, c))
    s = np.log(poles.astype(complex)) / DT
    assert np.max(np.abs(poles)) < 0.998 and np.max(s.real) < -2.0  # every mode decays, within 0.5 s at worst
    assert min(-p.real / abs(p) for p in s) > 0.01


def test_the_gain_is_hanus_b_over_d_when_the_controller_zeros_are_stable() -> None:
    a = np.array([[0.9, 0.1], [0.0, 0.5]])
    b, c, d = np.array([1.0, 0.5]), np.array([0.2, -0.3]), 2.0
    assert np.max(np.abs(np.linalg.eigvals(a - np.outer(b, c) / d))) < 1.0
    np.testing.assert_allclose(anti_windup_gain(a, b, c, d, mismatch=1e-10), b / d, rtol=1e-4)


def test_unclamped_the_output_is_the_linear_controller(design) -> None:
    error = 0.01 * np.random.default_rng(3).standard_normal(1000)  # small: never clamped
    block = state_space_controller(design, LIMIT_NM)
    got = np.array([block.update(float(e)) for e in error])
    assert np.max(np.abs(got)) < LIMIT_NM
    np.testing.assert_allclose(got, control.forced_response(design.discrete, inputs=error).outputs, rtol=0, atol=1e-12)
    a, b, c, d = matrices(design)
    x, expected = np.zeros(len(b)), []
    for e in error:  # the same by a plain matrix recursion
        expected.append(c @ x + d * e)
        x = a @ x + b * e
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


def test_clamped_the_state_follows_the_observer_form(design) -> None:
    a, b, c, d = matrices(design)
    gain = anti_windup_gain(a, b, c, d)
    error = 20.0 * np.sin(np.arange(600) * 2 * np.pi / 200)  # in and out of saturation
    block = state_space_controller(design, LIMIT_NM)
    got = np.array([block.update(float(e)) for e in error])
    x, expected = np.zeros(len(b)), []
    for e in error:  # x+ = (A - L C) x + (B - L D) e + L sat(u)
        applied = float(np.clip(c @ x + d * e, -LIMIT_NM, LIMIT_NM))
        expected.append(applied)
        x = (a - np.outer(gain, c)) @ x + (b - gain * d) * e + gain * applied
    assert np.sum(np.abs(got) == LIMIT_NM) > 100  # the case is clamped often
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


def windup(block, error: float, cycles: int) -> tuple[float, float, int]:
    """Under a constant error for `cycles`: the share of cycles at +limit and the largest
    |state|; then the cycles the output stays at +limit once the error reverses."""
    clamped, largest = 0, 0.0
    for _ in range(cycles):
        clamped += block.update(error) == LIMIT_NM
        largest = max(largest, max(abs(v) for v in block._x))
    for k in range(1000):
        if block.update(-error) < LIMIT_NM:
            return clamped / cycles, largest, k
    return clamped / cycles, largest, 1000


def test_under_a_long_saturation_the_state_is_bounded_and_leaves_promptly(design) -> None:
    a, b, c, d = matrices(design)
    share, largest, stuck = windup(state_space_controller(design, LIMIT_NM), 5.0, 5000)
    _, largest_bare, stuck_bare = windup(StateSpaceController(a, b, c, d, LIMIT_NM), 5.0, 5000)  # L = 0
    print(f"{design.method}: largest |state| {largest:.3g} (without anti-windup {largest_bare:.3g}); "
          f"cycles at the limit after the reversal {stuck} ({stuck_bare})")
    assert share > 0.99  # the case is a saturation, not a transient
    assert largest_bare > 10 * largest  # without L the near-integrator (hinf: the unstable pair) winds up
    assert stuck <= 1  # conditioned, the output leaves the limit at once (h2 without L: not in 1000 cycles)


def step_on_the_exact_plant(block, value: float = 10.0, cycles: int = 1000) -> tuple[float, float]:
    """Motor velocity overshoot [%] and the largest |twist| [rad] of a velocity step with the
    torque clamped, on the simulator's exact discrete plant (its delay and current-loop lag)."""
    g = plant_ss(PLANT, DT)
    x, velocity, twist = np.zeros(g.nstates), [], []
    for _ in range(cycles):
        y = g.C @ x  # (pm, wm, pl, wl)
        velocity.append(y[1])
        twist.append(y[0] - y[2])
        x = g.A @ x + g.B[:, 0] * block.update(float(value - y[1]))
    return 100.0 * (max(velocity) / value - 1.0), float(np.max(np.abs(twist)))


@pytest.mark.parametrize("value", [10.0, 20.0])
def test_on_the_exact_plant_the_step_overshoots_no_more_than_the_linear_loop(design, value: float) -> None:
    overshoot_pct, _ = step_on_the_exact_plant(state_space_controller(design, LIMIT_NM), value)
    held_pct, _ = step_on_the_exact_plant(StateHold(design, LIMIT_NM), value)
    linear_pct, _ = step_on_the_exact_plant(state_space_controller(design, 1e9), value=1.0)
    print(f"{design.method}: {value:g} rad/s step overshoot {overshoot_pct:.1f} % (state held: {held_pct:.1f} %, "
          f"the unclamped linear loop: {linear_pct:.1f} %)")
    assert overshoot_pct < linear_pct  # the clamp adds no overshoot to what the 1-DOF design has anyway
    if design.method == "h2":  # its state-hold diverges (the run trips); hinf's holds a stale state, fine here
        assert held_pct > 150.0 and overshoot_pct < 45.0
