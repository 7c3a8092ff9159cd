"""Predicted beside measured for every signal figure (issue 14, point 3): each lab's run on
`sim-paper` measures what the loop model, driven by the run's own reference and
disturbance (runtime.design.predicted), predicts; where the model leaves something out
(quantisation, a wrong design model) they disagree, and where the loop model does not
hold the controller the figure says why it has no prediction.

Tolerances. `sim-paper` is the ideal rig: no Coulomb friction, ripple, cogging, imbalance,
quantisation or noise, so the simulator is the loop model's own exact discretisation and
the two agree to rounding (1e-9 and better) wherever the torque stays inside its limit. A
velocity step of 10 rad/s clamps the torque for its first milliseconds at high gains
(anti-windup acts, the linear model has no clamp), which leaves a trace of about 3e-5 in
high-gain-paradox's disturbance peaks a second later: 1e-3 covers it with margin, and every
figure is held to that one stated tolerance. A failure therefore means a real difference
between the chain and the model of it, not noise.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import pytest

from runtime.config.load import presets_dir
from runtime.config.schema import SignalMetric
from runtime.design.analysis import analyze
from runtime.design.loopmodel import flexible_mode, loop_spec
from runtime.design.analysis import predict_signals
from runtime.design.models import load_plant_params
from runtime.headless import run_headless
from runtime.presets import load_preset

pytestmark = pytest.mark.slow

RELATIVE_TOLERANCE = 1e-3  # ideal rig: the linear model is the simulator's (see the docstring)
COVERED_LABS = ("collocated-pi", "high-gain-paradox", "non-collocated", "lowpass-noise", "notch-prefilter",
                "notch-control", "shaper-zv", "shaper-zvd", "shaper-ei", "feedforward-snap", "dob-disturbance",
                "mimo-two-motors", "hinf-mixed")


def figures(preset: str, *overrides: str, rig: str = "sim-paper") -> dict:
    code, summary = run_headless(preset, rig=rig, overrides=overrides, as_fast_as_possible=True, out=io.StringIO(),
                                 baseline=False)
    assert code == 0 and not summary["tripped"], summary["trips"]
    return summary["lesson_figures"]


def signal_figure_names(preset: str) -> list[str]:
    return [m.name for m in load_preset(preset).preset.lesson if isinstance(m, SignalMetric)]


@pytest.mark.parametrize("preset", COVERED_LABS)
def test_every_signal_figure_measured_agrees_with_its_prediction(preset: str) -> None:
    got = figures(preset)
    names = signal_figure_names(preset)
    assert names
    for name in names:
        figure = got[name]
        assert figure["predicted"] is not None, (name, figure.get("why_no_prediction"))
        assert figure["predicted_on"] == "the plant of rig sim-paper"
        assert math.isfinite(figure["measured"]), name
        assert figure["measured"] == pytest.approx(figure["predicted"], rel=RELATIVE_TOLERANCE, abs=1e-12), name


def test_quantised_encoder_noise_is_what_the_linear_model_does_not_predict() -> None:
    """Lab 4 on its own rig: the torque noise is quantisation turned into torque by the
    PID, which the linear model does not hold: measured more than 100 times the predicted
    (about 7000 times; the prediction is the loop's deterministic residue)."""
    got = figures("lowpass-noise", rig="sim-paper-quantized")
    noise = got["torque_noise_rms_nm"]
    assert noise["measured"] > 1e-3 and noise["measured"] > 100.0 * noise["predicted"]


def _wrong_model(tmp_path: Path) -> Path:
    """The rig's plant with the shaft 1.44 times stiffer: every resonance 20 % high."""
    text = (presets_dir() / "models" / "paper-model7.yaml").read_text(encoding="utf-8")
    text = text.replace("name: paper-model7", "name: stiff-by-44-percent")
    text = text.replace("shaft_stiffness_nm_per_rad: 15.318", f"shaft_stiffness_nm_per_rad: {15.318 * 1.44:.4f}")
    path = tmp_path / "stiff.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_shaper_designed_on_a_20_percent_wrong_model_predicts_less_vibration_than_the_run_shows(
        tmp_path: Path) -> None:
    """The ZV shaper designed on a model whose flexible mode is 20 % high: on that model it
    cancels the mode, and the prediction (made on the model the shaper was designed on)
    says the move ends still; the bench (sim-paper) rings. Measured more than 10 times
    the predicted (about 45 times)."""
    model = _wrong_model(tmp_path)
    experiment = load_preset("shaper-zv", "sim-paper")
    dt = experiment.rig.period_s
    spec = loop_spec(experiment.preset, dt)
    w_true = flexible_mode(experiment.rig.plant, spec, dt)[0]
    w_model = flexible_mode(load_plant_params(str(model)), spec, dt)[0]
    assert w_model / w_true == pytest.approx(1.2, abs=0.01)
    residual = figures("shaper-zv", f"shaper.model={model}")["residual_vibration_rad"]
    assert residual["predicted_on"] == f"model file {model}"
    assert residual["measured"] > 10.0 * residual["predicted"]


@pytest.mark.parametrize("preset", ["collocated-pi", "notch-prefilter", "non-collocated", "dob-disturbance",
                                    "mimo-two-motors"])
def test_predicted_velocity_is_the_analysis_step_response_scaled_and_delayed(preset: str) -> None:
    """Two constructions of the same loop: the two-input closed loop of runtime.design.predicted
    driven by the 10 rad/s step at 0.1 s, and the analysis' unit step response (the one-input
    loop of runtime.design.loopmodel, through the prefilter; for the DOB and MIMO the
    reference path of runtime.design.analysis_dob / analysis_mimo): equal to rounding (1e-9)."""
    experiment = load_preset(preset, "sim-paper")
    analysis = analyze(experiment, points=50, step_s=0.4)
    prediction = predict_signals(experiment, 500)
    delay = int(round(0.1 / experiment.rig.period_s))
    output = prediction.signals[analysis.output]
    assert output[:delay] == pytest.approx(0.0, abs=1e-12)
    assert output[delay:] == pytest.approx(10.0 * analysis.step[:500 - delay], rel=1e-9, abs=1e-9)
