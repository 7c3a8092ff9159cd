"""Pid against analytic results and python-control's discrete closed loop."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from runtime.blocks.pid import Pid
from runtime.config.schema import PidParams
from runtime.design.preset_blocks import pid_from_params

J_KG_M2 = 1.3602e-3  # motor + load inertia of the paper's bench (rigid body)


def make_pid(
    kp: float = 0.0,
    ki: float = 0.0,
    kd: float = 0.0,
    dt_s: float = 1e-3,
    tau_s: float = 5e-4,
    limit: float = 1e9,
) -> Pid:
    return Pid(kp, ki, kd, dt_s, tau_s, limit)


def integrator_loop(
    pid: Pid, setpoint: float, n: int, inertia: float = J_KG_M2
) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop on J dx/dt = u, exact ZOH: x[k+1] = x[k] + u[k] dt/J. Returns (x, u)."""
    x, xs, us = 0.0, np.empty(n), np.empty(n)
    for k in range(n):
        xs[k] = x
        us[k] = pid.update(setpoint, x)
        x += us[k] * pid.dt_s / inertia
    return xs, us


# ---------------------------------------------------------------- the three terms


@pytest.mark.parametrize("kp", [0.0, 0.25, 3.0])
@pytest.mark.parametrize(
    ("setpoint", "measurement"), [(1.0, 0.0), (-2.0, 0.5), (0.3, 0.3), (1e3, -1e3)]
)
def test_p_only_output_is_kp_times_error(kp: float, setpoint: float, measurement: float) -> None:
    limit = 50.0
    pid = make_pid(kp=kp, limit=limit)
    for _ in range(3):
        u = pid.update(setpoint, measurement)
    expected = kp * (setpoint - measurement)
    assert pid.p_term == pytest.approx(expected, rel=1e-15)
    assert (pid.i_term, pid.d_term) == (0.0, 0.0)
    assert u == pid.output == pytest.approx(max(-limit, min(limit, expected)), rel=1e-15)
    assert pid.saturated == (abs(expected) > limit)


@pytest.mark.parametrize("dt_s", [1e-4, 1e-3, 5e-3])
@pytest.mark.parametrize(("ki", "error"), [(10.0, 0.5), (200.0, -0.02), (1.0, 3.0)])
def test_integral_ramps_at_ki_times_error(ki: float, error: float, dt_s: float) -> None:
    pid = make_pid(ki=ki, dt_s=dt_s)
    u = np.array([pid.update(error, 0.0) for _ in range(500)])
    # backward Euler: the increment of cycle k is in the output of cycle k
    assert_allclose(u, ki * error * dt_s * np.arange(1, 501), rtol=1e-12)
    assert_allclose(np.diff(u) / dt_s, ki * error, rtol=1e-9)


@pytest.mark.parametrize("slope", [2.0, -40.0])
@pytest.mark.parametrize("dt_s", [1e-4, 1e-3])
@pytest.mark.parametrize("tau_s", [2e-4, 5e-4, 5e-3])
def test_derivative_of_a_measurement_ramp_is_the_first_order_response(
    tau_s: float, dt_s: float, slope: float
) -> None:
    kd = 0.01
    pid = make_pid(kd=kd, dt_s=dt_s, tau_s=tau_s)
    k = np.arange(max(400, int(30 * tau_s / dt_s)))
    d = np.array([(pid.update(7.0, 1.0 + slope * i * dt_s), pid.d_term)[1] for i in k])
    # -kd * slope * (1 - exp(-t/tau)), exactly at the samples (ramp-invariant discretisation)
    assert_allclose(d, -kd * slope * (1.0 - np.exp(-k * dt_s / tau_s)), rtol=1e-9, atol=1e-15)
    assert_allclose(d[-1], -kd * slope, rtol=1e-12)


@pytest.mark.parametrize("step", [1.0, -25.0])
def test_no_derivative_kick_on_a_setpoint_step(step: float) -> None:
    kp, ki, kd, dt_s = 0.2, 5.0, 0.05, 1e-3
    pid = make_pid(kp, ki, kd, dt_s)
    setpoints = np.where(np.arange(20) < 10, 0.0, step)
    u, d = np.empty(20), np.empty(20)
    for k, r in enumerate(setpoints):
        u[k] = pid.update(r, 0.3)
        d[k] = pid.d_term
    assert np.all(d == 0.0)
    # the jump is only P and this cycle's I increment; a kick would add kd*step/dt = 50*step
    assert_allclose(u[10] - u[9], kp * step + ki * dt_s * (step - 0.3), rtol=1e-12)


def test_feedforward_is_inside_the_clamp() -> None:
    pid = make_pid(kp=1.0, ki=100.0, limit=0.5)
    assert pid.update(0.1, 0.0, feedforward=0.3) == pytest.approx(0.1 + 0.01 * 1 + 0.3, rel=1e-12)
    assert not pid.saturated
    assert pid.update(0.1, 0.0, feedforward=0.45) == 0.5
    assert pid.saturated


@pytest.mark.parametrize("kd", [0.0, 0.01])
@pytest.mark.parametrize(
    ("setpoint", "measurement"), [(1.0, math.nan), (1.0, math.inf), (-math.inf, 0.0)]
)
def test_a_non_finite_input_is_not_hidden_by_the_clamp(
    setpoint: float, measurement: float, kd: float
) -> None:
    pid = make_pid(kp=0.2, ki=10.0, kd=kd, limit=0.5)
    pid.update(1.0, 0.0)
    # NaN, not a full-torque bound, so that the safety supervisor sees the fault
    assert math.isnan(pid.update(setpoint, measurement))
    assert math.isnan(pid.update(1.0, 0.0))  # the state stays faulted ...
    pid.reset()
    assert pid.update(1.0, 0.0) == pytest.approx(0.2 + 0.01, rel=1e-12)  # ... until reset


# ---------------------------------------------------------------- anti-windup


def naive_pi_loop(
    kp: float, ki: float, dt_s: float, limit: float, setpoint: float, n: int
) -> np.ndarray:
    """The same loop with a textbook integrator that keeps integrating while clamped."""
    x, integral, xs = 0.0, 0.0, np.empty(n)
    for k in range(n):
        xs[k] = x
        error = setpoint - x
        integral += ki * error * dt_s
        x += max(-limit, min(limit, kp * error + integral)) * dt_s / J_KG_M2
    return xs


@pytest.mark.parametrize("setpoint", [150.0, -80.0])
@pytest.mark.parametrize("omega_rad_s", [2 * math.pi * 10, 2 * math.pi * 40])
def test_anti_windup_leaves_the_limit_when_the_error_turns(
    setpoint: float, omega_rad_s: float
) -> None:
    dt_s, limit, n = 1e-3, 0.5, 3000
    kp, ki = J_KG_M2 * omega_rad_s, J_KG_M2 * omega_rad_s**2 / 4  # zeta = 1 when unsaturated
    pid = make_pid(kp, ki, dt_s=dt_s, limit=limit)
    x, u = integrator_loop(pid, setpoint, n)
    error = setpoint - x
    turned = int(np.argmax(error * np.sign(setpoint) < 0))  # first cycle past the setpoint
    assert turned > 0.9 * abs(setpoint) * J_KG_M2 / limit / dt_s  # it was saturated all the way
    assert abs(u[turned]) < limit and abs(u[turned - 1]) <= limit
    overshoot = np.max((x - setpoint) * np.sign(setpoint))
    naive = naive_pi_loop(kp, ki, dt_s, limit, setpoint, n)
    naive_overshoot = np.max((naive - setpoint) * np.sign(setpoint))
    assert overshoot < 0.02 * abs(setpoint) and naive_overshoot > 10 * overshoot
    assert_allclose(x[-1], setpoint, rtol=1e-3)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_integrator_stops_exactly_at_the_limit(sign: float) -> None:
    kp, ki, error, limit = 0.02, 50.0, 10.0 * sign, 0.5
    pid = make_pid(kp=kp, ki=ki, limit=limit)
    history = np.array([(pid.update(error, 0.0), pid.i_term)[1] for _ in range(2000)])
    # it integrates at ki*e until P + I reaches the limit, takes the last step only up
    # to it, and then stays: I = limit - kp*e exactly (no windup beyond the limit)
    assert_allclose(history[-1], sign * limit - kp * error, rtol=1e-12)
    assert np.all(np.abs(history) <= abs(sign * limit - kp * error) * (1 + 1e-12))
    assert pid.output == sign * limit and pid.saturated
    assert abs(pid.update(-0.01 * sign, 0.0)) < limit  # leaves the limit at the first turned error
    assert not pid.saturated


# ---------------------------------------------------------------- bumpless set_gain


def smooth_inputs(n: int, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) * dt_s
    return 40.0 + 5.0 * np.sin(2 * math.pi * 1 * t), 38.0 + 2.0 * np.sin(
        2 * math.pi * 1.5 * t + 1.0
    )


@pytest.mark.parametrize(
    ("name", "new_value"),
    [("kp", 0.6), ("kp", 0.0), ("ki", 60.0), ("ki", 0.0), ("kd", 0.004), ("kd", 0.0)],
)
def test_set_gain_is_bumpless(name: str, new_value: float) -> None:
    dt_s, n, k0 = 1e-3, 400, 200
    r, y = smooth_inputs(n, dt_s)
    changed, unchanged = make_pid(0.2, 20.0, 0.001, dt_s), make_pid(0.2, 20.0, 0.001, dt_s)
    u_changed, u_unchanged, rates = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        if k == k0:
            old_value = getattr(changed, name)
            changed.set_gain(name, new_value)
        u_changed[k] = changed.update(r[k], y[k])
        u_unchanged[k] = unchanged.update(r[k], y[k])
        rates[k] = -unchanged.d_term / 0.001  # the filtered measurement rate
    delta, e = new_value - old_value, r - y
    expected = {
        "kp": delta * (e[k0] - e[k0 - 1]),
        "ki": delta * dt_s * e[k0],
        "kd": -delta * (rates[k0] - rates[k0 - 1]),
    }
    assert_allclose(u_changed[k0] - u_unchanged[k0], expected[name], rtol=1e-8, atol=1e-15)
    if name != "ki":  # a kp or kd step applied as is would move the output by this much
        naive_jump = {"kp": delta * e[k0], "kd": -delta * rates[k0]}[name]
        assert abs(u_changed[k0] - u_unchanged[k0]) < 0.1 * abs(naive_jump)
    step = np.abs(np.diff(u_changed))  # a bump is a lone spike in the output's increments
    assert step[k0 - 1] < 1.5 * max(step[k0 - 2], step[k0])
    assert getattr(changed, name) == new_value


@pytest.mark.parametrize(
    ("name", "value"), [("kq", 1.0), ("Kp", 1.0), ("kp", -0.1), ("ki", math.nan), ("kd", math.inf)]
)
def test_set_gain_refuses_unknown_names_and_bad_values(name: str, value: float) -> None:
    pid = make_pid(0.2, 20.0)
    with pytest.raises(ValueError):
        pid.set_gain(name, value)
    assert (pid.kp, pid.ki, pid.kd) == (0.2, 20.0, 0.0)


# ---------------------------------------------------------------- reset


def test_reset_sets_the_integral_and_gives_no_derivative_kick() -> None:
    kp, ki, kd, dt_s = 0.2, 10.0, 0.05, 1e-3
    pid = make_pid(kp, ki, kd, dt_s)
    for k in range(50):
        pid.update(1.0, 0.01 * k)
    pid.reset(0.3)
    assert pid.i_term == 0.3
    u = pid.update(1.0, 123.0)  # far from the last measurement before the reset
    assert pid.d_term == 0.0
    assert_allclose(u, kp * (1.0 - 123.0) + 0.3 + ki * dt_s * (1.0 - 123.0), rtol=1e-12)


# ---------------------------------------------------------------- closed loop


def discrete_pid_loop(
    kp: float, ki: float, kd: float, dt_s: float, tau_s: float
) -> control.StateSpace:
    """r -> x of the loop: u = C_pi (r - x) - D x on P = c2d(1/(J s), zoh)."""
    plant = control.c2d(control.tf([1.0], [J_KG_M2, 0.0]), dt_s, "zoh")
    z = control.tf([1.0, 0.0], [1.0], dt_s)
    c_pi = kp + ki * dt_s * z / (z - 1)  # backward Euler
    a = -math.expm1(-dt_s / tau_s)
    derivative = kd * a / dt_s * (z - 1) / (z - (1 - a))
    # combined in state space: the polynomial form is ill-conditioned (poles near z = 1)
    plant, c_pi, derivative = control.ss(plant), control.ss(c_pi), control.ss(derivative)
    return control.feedback(plant, c_pi + derivative) * c_pi


@pytest.mark.parametrize("dt_s", [1e-4, 1e-3])
@pytest.mark.parametrize(
    ("zeta", "omega_rad_s", "kd"),
    [(0.7, 2 * math.pi * 10, 0.0), (0.4, 2 * math.pi * 30, 0.0), (1.0, 2 * math.pi * 10, 2e-5)],
)
def test_closed_loop_matches_python_control(
    zeta: float, omega_rad_s: float, kd: float, dt_s: float
) -> None:
    kp, ki, tau_s = 2 * zeta * omega_rad_s * J_KG_M2, omega_rad_s**2 * J_KG_M2, 5e-4
    n = int(0.5 / dt_s)
    x, _ = integrator_loop(make_pid(kp, ki, kd, dt_s, tau_s), 1.0, n)
    expected = control.step_response(
        discrete_pid_loop(kp, ki, kd, dt_s, tau_s), np.arange(n) * dt_s
    ).outputs
    assert_allclose(x, expected, atol=1e-9)


def continuous_pi_step(t: np.ndarray, kp: float, ki: float) -> np.ndarray:
    """Step response of (kp s + ki)/(J s^2 + kp s + ki): the PI on 1/(J s), by residues."""
    p1, p2 = np.roots([J_KG_M2, kp, ki]).astype(complex)
    terms = [
        (kp * p + ki) / (J_KG_M2 * p * (p - q)) * np.exp(p * t) for p, q in ((p1, p2), (p2, p1))
    ]
    return np.real(1.0 + terms[0] + terms[1])


@pytest.mark.parametrize(
    ("zeta", "omega_rad_s"),
    [(0.7, 2 * math.pi * 10), (0.4, 2 * math.pi * 20), (1.5, 2 * math.pi * 5)],
)
def test_closed_loop_converges_to_the_continuous_pi_response(
    zeta: float, omega_rad_s: float
) -> None:
    kp, ki = 2 * zeta * omega_rad_s * J_KG_M2, omega_rad_s**2 * J_KG_M2
    errors = []
    for dt_s in (1e-3, 1e-4):
        n = int(1.0 / dt_s)
        x, _ = integrator_loop(make_pid(kp, ki, dt_s=dt_s), 1.0, n)
        errors.append(np.max(np.abs(x - continuous_pi_step(np.arange(n) * dt_s, kp, ki))))
        assert_allclose(x[-1], 1.0, atol=1e-3)
    # first order in dt (measured ~0.5-0.7 omega dt): ten times finer, ten times closer
    assert errors[0] < omega_rad_s * 1e-3
    assert 8.0 < errors[0] / errors[1] < 12.0


# ---------------------------------------------------------------- construction


def test_from_params_takes_the_limit_or_the_default() -> None:
    params = PidParams(kp=0.3, ki=12.0, kd=0.001, derivative_filter_s=0.002)
    pid = pid_from_params(params, 1e-3, default_limit=0.5)
    assert (pid.kp, pid.ki, pid.kd, pid.dt_s, pid.derivative_filter_s, pid.output_limit) == (
        0.3,
        12.0,
        0.001,
        1e-3,
        0.002,
        0.5,
    )
    limited = pid_from_params(
        params.model_copy(update={"output_limit_nm": 0.2}), 1e-3, default_limit=0.5
    )
    assert limited.output_limit == 0.2


@pytest.mark.parametrize(
    "bad",
    [
        dict(kp=-1.0),
        dict(ki=math.nan),
        dict(dt_s=0.0),
        dict(derivative_filter_s=0.0),
        dict(output_limit=-0.5),
    ],
)
def test_constructor_refuses_bad_parameters(bad: dict[str, float]) -> None:
    args = dict(kp=0.1, ki=1.0, kd=0.0, dt_s=1e-3, derivative_filter_s=5e-4, output_limit=0.5) | bad
    with pytest.raises(ValueError):
        Pid(**args)
