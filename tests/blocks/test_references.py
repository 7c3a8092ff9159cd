"""References and motion profiles against their analytic shapes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from runtime.blocks.references import (
    Ramp,
    Reference,
    SCurve,
    Sequence,
    Step,
    Trapezoid,
)
from runtime.config import schema
from runtime.design.preset_blocks import make_reference


def sample(ref: Reference, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(value, rate, accel) of `ref` at each of `t`, as three arrays."""
    values = np.array([ref.at(float(ti)) for ti in t])
    return values[:, 0], values[:, 1], values[:, 2]


def trapezoid_integral(y: np.ndarray, dt_s: float) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1])) * dt_s)


# ---------------------------------------------------------------- step, ramp, sequence


@pytest.mark.parametrize(("value", "at_s"), [(2.0, 0.0), (-0.5, 0.3)])
def test_step(value: float, at_s: float) -> None:
    step = Step(value, at_s)
    assert step.at(at_s - 1e-9) == (0.0, 0.0, 0.0)
    assert step.at(at_s) == step.at(at_s + 100.0) == (value, 0.0, 0.0)


@pytest.mark.parametrize(("slope", "duration_s", "at_s"), [(3.0, 2.0, 0.0), (-40.0, 0.25, 1.0)])
def test_ramp(slope: float, duration_s: float, at_s: float) -> None:
    ramp = Ramp(slope, duration_s, at_s)
    assert ramp.at(at_s - 1e-9) == (0.0, 0.0, 0.0)
    assert_allclose(
        ramp.at(at_s + 0.4 * duration_s), (slope * 0.4 * duration_s, slope, 0.0), rtol=1e-12
    )
    assert (
        ramp.at(at_s + duration_s)
        == ramp.at(at_s + 10 * duration_s)
        == (slope * duration_s, 0.0, 0.0)
    )
    assert ramp.end_s == at_s + duration_s


def test_sequence_is_the_sum_of_its_items() -> None:
    items = [
        Step(1.0, 0.1),
        Ramp(2.0, 0.5, 0.2),
        Trapezoid(-3.0, 10.0, 50.0, 0.4),
        SCurve(0.7, 2.0, 20.0, 500.0, 0.0),
    ]
    sequence = Sequence(items)
    t = np.linspace(0.0, 2.0, 2001)
    for column in range(3):
        expected = sum(sample(item, t)[column] for item in items)
        assert_allclose(sample(sequence, t)[column], expected, rtol=1e-14, atol=1e-14)
    assert sequence.end_s == max(item.end_s for item in items)


# ---------------------------------------------------------------- trapezoid


@pytest.mark.parametrize("at_s", [0.0, 0.25])
@pytest.mark.parametrize(
    ("distance", "max_rate", "max_accel"),
    [
        (6.0, 2.0, 4.0),
        (-6.0, 2.0, 4.0),
        (100.0, 50.0, 200.0),
        (1.0, 5.0, 4.0),
        (-0.01, 300.0, 2000.0),
    ],
)
def test_trapezoid_analytic(
    distance: float, max_rate: float, max_accel: float, at_s: float
) -> None:
    ref = Trapezoid(distance, max_rate, max_accel, at_s)
    d = abs(distance)
    if d >= max_rate**2 / max_accel:  # trapezoidal: t = d/v + v/a, peak v
        peak, duration = max_rate, d / max_rate + max_rate / max_accel
    else:  # triangular: peak sqrt(d a), t = 2 sqrt(d/a)
        peak, duration = math.sqrt(d * max_accel), 2 * math.sqrt(d / max_accel)
    assert ref.duration_s == pytest.approx(duration, rel=1e-12)
    assert ref.peak_rate == pytest.approx(peak, rel=1e-12)
    dt_s = ref.duration_s / 20000
    t = at_s + np.arange(20001) * dt_s
    x, v, a = sample(ref, t)
    assert_allclose(trapezoid_integral(v, dt_s), distance, rtol=1e-6)  # area under the rate
    assert_allclose(np.max(np.abs(v)), peak, rtol=1e-6)
    assert ref.at(at_s + ref.duration_s) == (distance, 0.0, 0.0)
    assert ref.at(at_s - 1e-12) == (0.0, 0.0, 0.0)
    assert_allclose(ref.at(at_s + 0.5 * ref.duration_s)[0], 0.5 * distance, rtol=1e-12)
    assert set(np.round(np.abs(a) / max_accel, 12)) <= {0.0, 1.0}


# ---------------------------------------------------------------- S-curve

# (distance, v, a, j, which limits the move reaches)
SCURVE_CASES = [
    (10.0, 2.0, 4.0, 40.0, "v and a"),
    (-10.0, 2.0, 4.0, 40.0, "v and a"),
    (10.0, 2.0, 4.0, 2.0, "v only"),  # v j < a^2
    (1.0, 2.0, 4.0, 40.0, "a only"),  # no cruise, d >= 2 a^3/j^2 = 0.08
    (0.05, 2.0, 4.0, 40.0, "none"),  # d < 0.08
    (0.08, 2.0, 4.0, 40.0, "a only"),  # the border: a reached at one instant
    (6.283, 50.0, 200.0, 1e5, "a only"),
]


def scurve_duration(d: float, v: float, a: float, j: float, case: str) -> float:
    """The analytic durations of the four shapes of a rest-to-rest double-S move."""
    if case == "v and a":
        return d / v + v / a + a / j
    if case == "v only":
        return d / v + 2 * math.sqrt(v / j)
    if case == "a only":
        peak = (-a * a / j + math.sqrt((a * a / j) ** 2 + 4 * d * a)) / 2  # d = vp (vp/a + a/j)
        return 2 * (peak / a + a / j)
    return 4 * (d / (2 * j)) ** (1 / 3)


@pytest.mark.parametrize(("distance", "max_rate", "max_accel", "max_jerk", "case"), SCURVE_CASES)
def test_scurve_duration_and_limits(
    distance: float, max_rate: float, max_accel: float, max_jerk: float, case: str
) -> None:
    ref = SCurve(distance, max_rate, max_accel, max_jerk, at_s=0.1)
    assert ref.duration_s == pytest.approx(
        scurve_duration(abs(distance), max_rate, max_accel, max_jerk, case), rel=1e-12
    )
    t = 0.1 + np.linspace(0.0, ref.duration_s, 40001)
    x, v, a = sample(ref, t)
    for peak, limit, sampled, name in (
        (ref.peak_rate, max_rate, v, "v"),
        (ref.peak_accel, max_accel, a, "a"),
    ):
        if name in case:  # this limit is reached ...
            assert peak == pytest.approx(limit, rel=1e-12)
        else:  # ... or not
            assert peak < limit * (1 - 1e-6)
        assert peak * (1 - 1e-3) <= np.max(np.abs(sampled)) <= peak * (1 + 1e-12)
    jerk = np.diff(a) / np.diff(t)
    assert np.max(np.abs(jerk)) <= max_jerk * (1 + 1e-6)
    assert ref.at(0.1 + ref.duration_s) == (distance, 0.0, 0.0)


@pytest.mark.parametrize(("distance", "max_rate", "max_accel", "max_jerk", "case"), SCURVE_CASES)
def test_scurve_is_continuous_at_every_corner(
    distance: float, max_rate: float, max_accel: float, max_jerk: float, case: str
) -> None:
    ref = SCurve(distance, max_rate, max_accel, max_jerk)
    tj, ta, end = ref.jerk_time_s, ref.accel_time_s, ref.duration_s
    corners = [0.0, tj, ta - tj, ta, end / 2, end - ta, end - ta + tj, end - tj, end]
    eps = 1e-9 * end
    for corner in corners:
        before, after = np.array(ref.at(corner - eps)), np.array(ref.at(corner + eps))
        scale = np.array([abs(distance), max_rate, max_accel])
        assert_allclose(before / scale, after / scale, atol=1e-6, err_msg=f"corner at {corner}")


@pytest.mark.parametrize(
    "ref",
    [
        Trapezoid(3.0, 2.0, 5.0, 0.1),
        Trapezoid(-0.2, 2.0, 5.0),
        SCurve(3.0, 2.0, 5.0, 30.0, 0.1),
        SCurve(-0.05, 2.0, 5.0, 30.0),
        Ramp(2.0, 0.3, 0.05),
    ],
    ids=repr,
)
def test_derivatives_match_numerical_differentiation(ref: Trapezoid | SCurve | Ramp) -> None:
    h = 1e-6
    t = np.linspace(0.0, ref.end_s + 0.1, 997)[1:-1] + 1.234e-4  # off the corners
    x, v, a = sample(ref, t)
    x_plus, v_plus, _ = sample(ref, t + h)
    x_minus, v_minus, _ = sample(ref, t - h)
    smooth = (
        np.abs(a - sample(ref, t + h)[2]) + np.abs(a - sample(ref, t - h)[2]) == 0.0
    )  # no accel corner within h
    if isinstance(ref, SCurve):
        smooth[:] = True  # accel is continuous: central differences are good everywhere
    assert_allclose(((x_plus - x_minus) / (2 * h))[smooth], v[smooth], atol=1e-6 * ref_scale(ref))
    assert_allclose(((v_plus - v_minus) / (2 * h))[smooth], a[smooth], atol=1e-4 * ref_scale(ref))


def ref_scale(ref: object) -> float:
    return float(getattr(ref, "max_accel", 1.0))


# ---------------------------------------------------------------- properties

distances = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False).filter(
    lambda d: abs(d) > 1e-6
)
limits = st.floats(min_value=1e-2, max_value=1e4)


def check_rest_to_rest(
    ref: Trapezoid | SCurve, distance: float, max_rate: float, max_accel: float
) -> tuple[np.ndarray, ...]:
    assert ref.at(ref.at_s - 1e-9) == (0.0, 0.0, 0.0)
    assert ref.at(ref.end_s) == (distance, 0.0, 0.0)
    t = ref.at_s + np.linspace(0.0, ref.duration_s, 2001)
    x, v, a = sample(ref, t)
    assert np.all(np.abs(v) <= max_rate * (1 + 1e-9)) and np.all(
        np.abs(a) <= max_accel * (1 + 1e-9)
    )
    assert np.all(
        np.diff(x) * math.copysign(1.0, distance) >= -1e-9 * abs(distance)
    )  # never backwards
    assert np.all(v * distance >= -1e-9 * abs(distance) * max_rate)
    assert_allclose(x[-2], distance, atol=abs(distance) * 1e-2 + max_rate * ref.duration_s / 2000)
    return x, v, a


@settings(max_examples=150, deadline=None)
@given(
    distance=distances,
    max_rate=limits,
    max_accel=st.floats(min_value=1e-2, max_value=1e7),
    at_s=st.floats(0.0, 100.0),
)
def test_trapezoid_is_rest_to_rest_within_limits(
    distance: float, max_rate: float, max_accel: float, at_s: float
) -> None:
    check_rest_to_rest(
        Trapezoid(distance, max_rate, max_accel, at_s), distance, max_rate, max_accel
    )


@settings(max_examples=150, deadline=None)
@given(
    distance=distances,
    max_rate=limits,
    max_accel=st.floats(min_value=1e-2, max_value=1e7),
    max_jerk=st.floats(min_value=1e-1, max_value=1e10),
)
def test_scurve_is_rest_to_rest_within_limits(
    distance: float, max_rate: float, max_accel: float, max_jerk: float
) -> None:
    ref = SCurve(distance, max_rate, max_accel, max_jerk, at_s=1.0)
    x, v, a = check_rest_to_rest(ref, distance, max_rate, max_accel)
    # the middle of a symmetric move is at half the distance, the analytic end of the first half
    assert_allclose(ref.at(1.0 + ref.duration_s / 2)[0], distance / 2, rtol=1e-9)


# ---------------------------------------------------------------- builder


def test_make_reference_builds_every_kind() -> None:
    spec = schema.SequenceRef(
        type="sequence",
        items=[
            schema.StepRef(type="step", at_s=0.1, value=1.0),
            schema.RampRef(type="ramp", at_s=0.2, slope_per_s=2.0, duration_s=0.5),
            schema.TrapezoidRef(
                type="trapezoid", at_s=0.3, distance=3.0, max_rate=10.0, max_accel=50.0
            ),
            schema.SCurveRef(
                type="scurve", at_s=0.4, distance=-1.0, max_rate=5.0, max_accel=40.0, max_jerk=900.0
            ),
        ],
    )
    built = make_reference(spec)
    assert isinstance(built, Sequence)
    assert [type(item) for item in built.items] == [Step, Ramp, Trapezoid, SCurve]
    assert [item.at_s for item in built.items] == [0.1, 0.2, 0.3, 0.4]
    assert_allclose(built.at(100.0), (1.0 + 1.0 + 3.0 - 1.0, 0.0, 0.0), rtol=1e-15)
