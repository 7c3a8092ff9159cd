"""Labs 8 and 8b measured beside predicted on `sim-paper` (issue 14): state feedback with its
observers and the H-infinity / H2 controller, predicted by runtime.design.analysis_statespace.

Tolerance: relative 1e-3, as every covered lab (tests/course/test_predicted_figures.py:
the ideal rig is the model's own discretisation), and absolute 1e-9 in the figure's unit,
because lab 8's steady errors are zero by its integral action and read 1e-12 to 1e-11 of
rounding on both sides (relatively they differ by 100 %). Lab 8's 10 rad/s step clamps the
torque far longer than the model's linear step allows (its reference gain is 1.92 N*m per
rad/s); the figures start 1.4 s later, when the loop, its observer exact through the clamp,
has forgotten it."""

from __future__ import annotations

import io

import pytest

from runtime.config.schema import SignalMetric
from runtime.design.analysis import analyze
from runtime.headless import run_headless
from runtime.presets import load_preset

pytestmark = pytest.mark.slow

RELATIVE_TOLERANCE = 1e-3
ABSOLUTE_TOLERANCE = 1e-9  # rad, rad/s: the rounding of an error the integrator makes zero
H2 = ("hinf-mixed", "robust.type=h2", "reference.value=2.0", "load_torque.value=0.01")
VARIANTS = [("lqr-observer",), ("lqr-observer", "state_feedback.observer=reduced"),
            ("lqr-observer", "state_feedback.type=poles"),
            ("hinf-mixed", "controller.velocity_source.type=encoder"), H2]
_RUNS: dict[tuple[str, ...], dict] = {}


def summary(preset: str, *overrides: str) -> dict:
    """The summary of one headless run, which must not trip (each case runs once)."""
    key = (preset, *overrides)
    if key not in _RUNS:
        code, result = run_headless(preset, rig="sim-paper", overrides=overrides, as_fast_as_possible=True,
                                    out=io.StringIO(), baseline=False)
        assert code == 0 and not result["tripped"], result["trips"]
        _RUNS[key] = result
    return _RUNS[key]


@pytest.mark.parametrize("case", VARIANTS, ids=lambda case: " ".join(case))
def test_every_signal_figure_measured_agrees_with_its_prediction(case: tuple[str, ...]) -> None:
    preset, *overrides = case
    got = summary(preset, *overrides)["lesson_figures"]
    names = [m.name for m in load_preset(preset).preset.lesson if isinstance(m, SignalMetric)]
    assert names
    for name in names:
        figure = got[name]
        assert figure["predicted"] is not None, (name, figure.get("why_no_prediction"))
        assert figure["predicted_on"] == "the plant of rig sim-paper"
        assert figure["measured"] == pytest.approx(figure["predicted"], rel=RELATIVE_TOLERANCE,
                                                   abs=ABSOLUTE_TOLERANCE), name


def test_lab_8_ringing_after_the_load_step_is_the_models() -> None:
    """The twist's least damped mode after the load step: measured 0.496, predicted alike, and
    the design's least damping (a model figure, named so) 0.521."""
    got = summary("lqr-observer")["lesson_figures"]
    ringing = got["twist_ringing_damping"]
    assert ringing["measured"] == pytest.approx(0.496, abs=0.005)
    assert ringing["measured"] == pytest.approx(ringing["predicted"], rel=1e-5)
    assert got["model_design_min_damping"]["measured"] is None
    assert got["model_design_min_damping"]["predicted"] == pytest.approx(0.521, abs=0.005)


def test_lab_8b_design_figures_stay_model_figures() -> None:
    """gamma is the synthesis' norm on its own continuous design problem (Pade delay, the
    weights): nothing of the run measures it, so the figure is model_achieved_norm, measured
    None; the disturbance peak is measured and predicted."""
    got = summary("hinf-mixed")["lesson_figures"]
    for name in ("model_achieved_norm", "model_sensitivity_peak", "model_design_min_damping"):
        assert got[name]["measured"] is None and got[name]["predicted"] is not None, name
    assert "achieved_norm" not in got
    assert got["model_achieved_norm"]["predicted"] == pytest.approx(1.18, abs=0.01)
    peak = got["disturbance_peak_error_rad_s"]
    assert peak["measured"] == pytest.approx(0.459, abs=0.001)
    assert peak["measured"] == pytest.approx(peak["predicted"], rel=1e-6)


def test_a_step_below_the_clamp_overshoots_as_predicted_and_the_labs_step_does_not() -> None:
    """Lab 8's analysis: 192 % overshoot per unit step, linear up to 0.26 rad/s. A 0.2 rad/s
    step overshoots exactly so; the lab's 10 rad/s step clamps, and overshoots 16 %."""
    analysis = analyze(load_preset("lqr-observer"), points=300)
    predicted_pct = 100.0 * (float(analysis.step.max()) - 1.0)
    assert analysis.largest_linear_step > 0.2
    small = summary("lqr-observer", "reference.value=0.2")["metrics"]["motor"]["overshoot_pct"]
    assert small == pytest.approx(predicted_pct, rel=1e-4)
    large = summary("lqr-observer")["metrics"]["motor"]["overshoot_pct"]
    assert large < 0.2 * predicted_pct


def test_the_h2_designs_2_rad_s_step_is_below_its_clamp_and_overshoots_as_predicted() -> None:
    preset, *overrides = H2
    analysis = analyze(load_preset(preset, overrides=tuple(overrides)), points=300)
    assert analysis.largest_linear_step > 2.0
    measured = summary(*H2)["metrics"]["motor"]["overshoot_pct"]
    assert measured == pytest.approx(100.0 * (float(analysis.step.max()) - 1.0), rel=1e-4)
