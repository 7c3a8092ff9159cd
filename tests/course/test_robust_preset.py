"""The H-infinity preset on the simulated rig: the synthesis meets its weights (norm near 1,
sensitivity peak within the asked M) and the loop halves the PI's disturbance error."""

from __future__ import annotations

import io

import pytest

from runtime.headless import run_headless

pytestmark = pytest.mark.slow


_RUNS: dict[tuple[str, ...], dict] = {}


def summary(*overrides: str) -> dict:
    """The summary of one headless run, which must not trip (each override set runs once)."""
    if overrides not in _RUNS:
        code, result = run_headless("hinf-mixed", overrides=overrides, as_fast_as_possible=True, out=io.StringIO())
        assert code == 0 and not result["tripped"], result["trips"]
        _RUNS[overrides] = result
    return _RUNS[overrides]


def lesson(*overrides: str) -> dict:
    """The summary's lesson of one headless run."""
    return summary(*overrides)["lesson"]


def test_hinf_mixed_meets_its_weights_and_beats_the_pi_on_the_load_step() -> None:
    hinf, pi = lesson(), lesson("robust=null")
    assert 1.0 <= hinf["achieved_norm"] < 1.5  # gamma near 1: the weights are nearly met
    assert hinf["sensitivity_peak"] < 2.0  # the asked M, on the exact discrete loop
    assert 0.05 < hinf["design_min_damping"] < 1.0
    assert hinf["disturbance_peak_error_rad_s"] < 0.6 * pi["disturbance_peak_error_rad_s"]
    assert abs(hinf["motor_steady_error_rad_s"]) < 0.01 and abs(hinf["load_steady_error_rad_s"]) < 0.01
    assert pi["achieved_norm"] is None  # the baseline has no synthesis to report


def test_h2_variant_minimises_an_average_and_does_not_bound_the_peak() -> None:
    h2 = lesson("robust.type=h2", "reference.value=2.0", "load_torque.value=0.01")
    assert h2["achieved_norm"] > 0.0  # the H2 norm of the closed loop, finite
    assert h2["sensitivity_peak"] > lesson()["sensitivity_peak"]  # only H-infinity bounds the peak of |S|
    assert abs(h2["motor_steady_error_rad_s"]) < 0.01


def test_both_designs_take_the_saturating_step_without_a_trip() -> None:
    # the 10 rad/s step clamps the torque (0.5 N*m) for about 20 ms; with the state held while
    # clamped (before the anti-windup) hinf overshot 32.0 % and h2 123 % and tripped the twist
    # limit at 0.18 s; measured with the conditioned state: 29.8 % and 39.2 %
    hinf, h2 = summary()["metrics"]["motor"], summary("robust.type=h2")["metrics"]["motor"]
    print(f"10 rad/s step overshoot: hinf {hinf['overshoot_pct']:.1f} %, h2 {h2['overshoot_pct']:.1f} %")
    assert hinf["overshoot_pct"] < 31.0
    assert h2["overshoot_pct"] < 45.0
    assert abs(lesson("robust.type=h2")["motor_steady_error_rad_s"]) < 0.01
