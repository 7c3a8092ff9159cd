"""VelocityLoop / CascadeController on a rigid plant, resets and builders."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from runtime.blocks.cascade import CascadeController, VelocityLoop
from runtime.blocks.estimators import EncoderVelocity
from runtime.blocks.filters import LowPass1, LowPass2, Passthrough
from runtime.blocks.pid import Pid
from runtime.blocks.references import SCurve, Trapezoid
from runtime.config import schema
from runtime.design.preset_blocks import build_cascade, build_velocity_loop

DT_S = 1e-3
J_KG_M2 = 2.7846e-4 + 1.0817e-3  # motor + load of the paper's bench, moving as one body
LIMIT_NM = 0.5
OMEGA_V = 2 * math.pi * 40  # velocity-loop bandwidth [rad/s]
KP_V, KI_V = J_KG_M2 * OMEGA_V, J_KG_M2 * OMEGA_V**2 / 4  # PI on 1/(J s), zeta = 1
KP_X = OMEGA_V / 4  # position loop well inside the velocity loop


class RigidPlant:
    """J dw/dt = u + load, integrated exactly over a cycle with u held (ZOH)."""

    def __init__(self) -> None:
        self.position_rad = 0.0
        self.velocity_rad_s = 0.0

    def step(self, torque_nm: float, dt_s: float) -> None:
        accel = torque_nm / J_KG_M2
        self.position_rad += self.velocity_rad_s * dt_s + 0.5 * accel * dt_s * dt_s
        self.velocity_rad_s += accel * dt_s


def make_cascade(vff: float = 1.0, aff: float = 1.0, filters: bool = False) -> CascadeController:
    pid = Pid(KP_V, KI_V, 0.0, DT_S, 5e-4, LIMIT_NM)
    feedback = LowPass1(500.0, DT_S) if filters else None
    torque = LowPass2(300.0, 0.7071, DT_S) if filters else None
    return CascadeController(KP_X, VelocityLoop(pid, feedback, torque), vff, aff, J_KG_M2)


def run_move(
    controller: CascadeController,
    move: Trapezoid | SCurve,
    duration_s: float,
    load_nm: float = 0.0,
    encoder: bool = False,
) -> dict[str, np.ndarray]:
    plant, n = RigidPlant(), int(round(duration_s / DT_S))
    estimator = EncoderVelocity(1000.0, DT_S) if encoder else None
    if estimator is not None:
        estimator.reset(0.0)
    out = {key: np.empty(n) for key in ("t", "ref", "x", "w", "u")}
    for k in range(n):
        t = k * DT_S
        x_ref, rate, accel = move.at(t)
        w = estimator.update(plant.position_rad) if estimator is not None else plant.velocity_rad_s
        u = controller.update(x_ref, rate, accel, plant.position_rad, w)
        row = (t, x_ref, plant.position_rad, plant.velocity_rad_s, u)
        for key, value in zip(out, row, strict=True):
            out[key][k] = value
        plant.step(u + load_nm, DT_S)
    return out


MOVE = Trapezoid(2 * math.pi, 50.0, 300.0, at_s=0.05)  # one turn; J * 300 = 0.41 N*m < limit


@pytest.mark.parametrize(
    "move", [MOVE, SCurve(-2 * math.pi, 50.0, 300.0, 3e4, at_s=0.05)], ids=["trapezoid", "scurve"]
)
@pytest.mark.parametrize(
    ("vff", "aff", "filters", "load_nm", "encoder"),
    [
        (1.0, 1.0, False, 0.0, False),
        (0.0, 0.0, False, 0.0, False),
        (1.0, 1.0, True, 0.0, False),
        (1.0, 1.0, False, 0.05, False),
        (1.0, 1.0, True, -0.05, True),
    ],
)
def test_move_ends_at_the_target_without_steady_state_error(
    move: Trapezoid | SCurve, vff: float, aff: float, filters: bool, load_nm: float, encoder: bool
) -> None:
    run = run_move(make_cascade(vff, aff, filters), move, move.end_s + 1.5, load_nm, encoder)
    settled = run["t"] > move.end_s + 1.0
    assert_allclose(run["x"][settled], move.distance, atol=2e-6)  # the integrator took the load
    assert_allclose(run["w"][settled], 0.0, atol=1e-3)
    assert_allclose(run["u"][settled], -load_nm, atol=1e-4)
    assert np.max(np.abs(run["u"])) <= LIMIT_NM


def test_feedforward_cuts_the_following_error() -> None:
    errors = {}
    for vff, aff in ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)):
        run = run_move(make_cascade(vff, aff), MOVE, MOVE.end_s + 0.2)
        errors[vff, aff] = np.max(np.abs(run["ref"] - run["x"]))
    # on a rigid plant the full feedforward leaves only the cycle's discretisation error
    assert errors[1.0, 1.0] < 0.05 * errors[1.0, 0.0] < 0.05 * errors[0.0, 0.0]
    assert errors[1.0, 1.0] < 1e-3


@pytest.mark.parametrize("filters", [False, True])
def test_reset_gives_no_jump(filters: bool) -> None:
    controller, stale = make_cascade(filters=filters), make_cascade(filters=filters)
    for c in (controller, stale):
        run_move(c, MOVE, 0.2, load_nm=0.1)  # integrator and filters loaded mid-move
    controller.reset(position_meas=1.234, velocity_meas=0.0)
    # re-enabled at standstill with the reference started at the measured position
    assert controller.update(1.234, 0.0, 0.0, 1.234, 0.0) == 0.0
    assert controller.velocity_ref == 0.0 and controller.pid.i_term == 0.0
    assert abs(stale.update(1.234, 0.0, 0.0, 1.234, 0.0)) > 0.01  # what skipping reset gives


def test_reset_while_moving_gives_no_jump() -> None:
    controller = make_cascade(filters=True)
    run_move(controller, MOVE, 0.2)
    controller.reset(position_meas=3.0, velocity_meas=20.0)
    # reference picked up at the measured state: x_ref = x, rate_ref = w
    u = [
        controller.update(3.0 + 20.0 * k * DT_S, 20.0, 0.0, 3.0 + 20.0 * k * DT_S, 20.0)
        for k in range(5)
    ]
    assert_allclose(u, 0.0, atol=1e-12)


def test_velocity_loop_is_the_composition_of_its_blocks() -> None:
    pid, feedback, torque = (
        Pid(0.3, 20.0, 0.002, DT_S, 5e-4, 0.4),
        LowPass1(200.0, DT_S),
        LowPass2(150.0, 0.5, DT_S),
    )
    loop = VelocityLoop(
        Pid(0.3, 20.0, 0.002, DT_S, 5e-4, 0.4), LowPass1(200.0, DT_S), LowPass2(150.0, 0.5, DT_S)
    )
    rng = np.random.default_rng(1)
    for ref, meas, ff in rng.normal(size=(300, 3)) * (10.0, 10.0, 0.1):
        expected = max(-0.4, min(0.4, torque.update(pid.update(ref, feedback.update(meas), ff))))
        assert loop.update(ref, meas, ff) == expected
        assert (loop.pid.p_term, loop.pid.i_term, loop.pid.d_term) == (
            pid.p_term,
            pid.i_term,
            pid.d_term,
        )


def test_torque_filter_output_stays_within_the_limit() -> None:
    loop = VelocityLoop(Pid(1.0, 0.0, 0.0, DT_S, 5e-4, 0.5), None, LowPass2(100.0, 0.2, DT_S))
    u = np.array([loop.update(1.0 if k < 50 else -1.0, 0.0) for k in range(200)])
    unclamped = LowPass2(100.0, 0.2, DT_S)
    raw = np.array([unclamped.update(0.5 if k < 50 else -0.5) for k in range(200)])
    assert np.max(np.abs(raw)) > 0.6  # the underdamped filter alone overshoots the limit
    assert np.max(np.abs(u)) == 0.5


# ---------------------------------------------------------------- builders

PID_SPEC = schema.PidParams(
    kp=0.3, ki=20.0, kd=0.001, derivative_filter_s=0.001, output_limit_nm=0.3
)
LP1_SPEC = schema.LowPass1(type="lowpass1", cutoff_hz=400.0)
LP2_SPEC = schema.LowPass2(type="lowpass2", cutoff_hz=250.0, damping=0.6)


def test_build_velocity_loop() -> None:
    spec = schema.VelocityPid(
        type="velocity_pid", velocity=PID_SPEC, feedback_filter=LP1_SPEC, torque_filter=LP2_SPEC
    )
    loop = build_velocity_loop(spec, DT_S, torque_limit_nm=0.5)
    pid = loop.pid
    assert (pid.kp, pid.ki, pid.kd, pid.derivative_filter_s, pid.output_limit, pid.dt_s) == (
        0.3,
        20.0,
        0.001,
        0.001,
        0.3,
        DT_S,
    )
    assert isinstance(loop.feedback_filter, LowPass1) and loop.feedback_filter.cutoff_hz == 400.0
    assert isinstance(loop.torque_filter, LowPass2) and loop.torque_filter.damping == 0.6
    bare = build_velocity_loop(
        schema.VelocityPid(type="velocity_pid", velocity=PID_SPEC), DT_S, torque_limit_nm=0.5
    )
    assert isinstance(bare.feedback_filter, Passthrough) and isinstance(
        bare.torque_filter, Passthrough
    )


@pytest.mark.parametrize(
    ("preset_limit", "torque_limit", "expected"),
    [(None, 0.5, 0.5), (0.3, 0.5, 0.3), (0.8, 0.5, 0.5)],
)
def test_build_cascade(preset_limit: float | None, torque_limit: float, expected: float) -> None:
    spec = schema.Cascade(
        type="cascade",
        position=schema.PositionParams(kp=60.0, velocity_feedforward=0.9, accel_feedforward=0.8),
        velocity=PID_SPEC.model_copy(update={"output_limit_nm": preset_limit}),
        torque_filter=LP1_SPEC,
    )
    cascade = build_cascade(spec, DT_S, torque_limit, inertia_kg_m2=J_KG_M2)
    assert (cascade.position_kp, cascade.velocity_feedforward, cascade.accel_feedforward) == (
        60.0,
        0.9,
        0.8,
    )
    assert cascade.pid.output_limit == expected  # never above the applied torque limit
    cascade.pid.set_gain("kp", 0.0)
    cascade.pid.set_gain("ki", 0.0)
    first = cascade.update(0.0, 0.0, 100.0, 0.0, 0.0)  # pure accel feedforward through the LowPass1
    assert_allclose(
        first, 0.8 * J_KG_M2 * 100.0 * (1 - math.exp(-2 * math.pi * 400.0 * DT_S)), rtol=1e-12
    )
