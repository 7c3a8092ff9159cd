"""What the rig sim-paper-bending says it teaches (its comment): a higher bending mode that
the model of the loop does not know limits the gain of lab 2, and a torque low-pass buys
stability back."""

from __future__ import annotations

import io

import pytest

from runtime.headless import run_headless

pytestmark = pytest.mark.slow
MODE_RAD_S = 1500.0  # presets/rigs/sim-paper-bending.yaml


def summary(rig: str, *overrides: str) -> dict:
    code, result = run_headless("high-gain-paradox", rig=rig, overrides=overrides, as_fast_as_possible=True,
                                out=io.StringIO())
    assert code == (2 if result["tripped"] else 0), result  # 2: an interlock tripped
    return result


def test_lab_2_is_stable_by_the_model_but_trips_on_the_bending_mode() -> None:
    ideal, bent = summary("sim-paper"), summary("sim-paper-bending")
    assert not ideal["tripped"] and bent["tripped"]
    assert bent["lesson"]["model_least_damped_mode_damping"] > 0.0  # the loop model knows no bending
    assert bent["trips"][0]["interlock"].startswith("oscillation"), bent["trips"]


def test_at_lower_gain_the_mode_still_grows_until_a_torque_lowpass_cuts_it() -> None:
    growing = summary("sim-paper-bending", "controller.velocity.kp=0.12")
    assert growing["tripped"]
    assert growing["lesson"]["load_oscillation_rad_s"] == pytest.approx(MODE_RAD_S, rel=0.02)
    filtered = summary("sim-paper-bending", "controller.velocity.kp=0.12", "controller.torque_filter.cutoff_hz=250")
    assert not filtered["tripped"], filtered["trips"]
