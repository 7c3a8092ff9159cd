"""Repetitive control and ILC on the loop model (issue 14; runtime.design.analysis_learning,
runtime.design.predicted_learning): the learning filters' convergence condition beside the
feedback loop underneath, cross-checked against the blocks and closed forms; and lab 11's
and lab 12's figures measured beside predicted on their rigs.

Tolerances. ILC on `sim-paper` (the loop model's own exact discretisation, the chain's own
learner in the prediction): every trial's RMS error agrees to 1e-6 relative (seen: 1e-9).
Lab 11 on `sim-paper-ripple`: the ripple, cogging and imbalance are evaluated along the
path the model predicts without them, which leaves out their dependence on the run's own
error; before the RC learns the periodic error agrees within 1 % (seen: 0.03 %), with the
plug-in RC within 3 % (seen: 0.4 %); the harmonic RC cancels its orders completely in the
model, so the measured residue (side bands, 8e-6 rad/s) is far above the predicted one.
"""

from __future__ import annotations

import io
import math
import subprocess
import sys

from dataclasses import replace

import control
import numpy as np
import pytest

from console.prediction import prediction_text
from runtime.blocks.repetitive import HarmonicCanceller
from runtime.config.schema import Bounds
from runtime.design import analysis_learning as al
from runtime.design.learning_blocks import without_learning
from runtime.design import loopmodel
from runtime.design.analysis import analyze, format_analysis
from runtime.design.ilc_lifted import lifted_matrix
from runtime.design.preview import preview
from runtime.headless import run_headless
from runtime.presets import load_preset
from runtime.design.learning_blocks import build_ilc

ILC_PRESETS = ("ilc-pd", "ilc-model", "ilc-norm-optimal", "ilc-basis")
PLUG_IN = ("repetitive.type=plug_in", "repetitive.gain=0.02", "repetitive.lead_samples=2")


def test_the_harmonic_filter_is_the_block_exactly() -> None:
    """C(z) of the module docstring against HarmonicCanceller fed the same error."""
    dt, w0 = 0.001, 2.0 * math.pi
    orders, responses = [1, 24], [0.8 - 0.3j, 0.05 + 0.2j]
    block = HarmonicCanceller(orders, w0, responses, 0.01, dt)
    block.start()
    e = np.random.default_rng(1).normal(size=3000)
    got = np.array([block.update(float(x)) for x in e])
    c = al.harmonic_filter(orders, w0, np.array(responses), 0.01, dt)
    want = control.forced_response(control.ss(c), T=np.arange(len(e)) * dt, U=e).outputs
    np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-7 * float(np.max(np.abs(got))))  # seen 1.5e-8: t sums dt


def test_the_harmonic_rc_converges_with_the_averaged_time_constant() -> None:
    """Exact model: every harmonic's error decays as (1 - g/2) per sample, tau = 2 dt / g."""
    a = analyze(load_preset("repetitive-ripple"), points=300)
    assert a.covered and a.stable and a.learning.converges and a.phase_margin_deg is not None
    for h in a.learning.harmonics:
        assert h["time_constant_s"] == pytest.approx(2.0 * 0.001 / 0.005, rel=0.25), h
        assert h["steady_attenuation"] == 0.0


def test_the_plug_in_condition_with_no_learning_is_q_alone() -> None:
    """kr = 0: |Q (1 - 0)| = 1/2 + 1/2 cos(w dt), largest (1) at the lowest frequency."""
    exp = load_preset("repetitive-ripple", overrides=("repetitive.type=plug_in", "repetitive.gain=0.0"))
    c = analyze(exp, points=300).learning
    assert c.value == pytest.approx(0.5 + 0.5 * math.cos(0.1 * 0.001), abs=1e-12)
    assert c.at_rad_s == pytest.approx(0.1)


def test_the_norm_optimal_map_is_symmetric_with_its_closed_form_radius() -> None:
    """I - L G = w (G'G + w I)^-1: symmetric, so its norm is its spectral radius, and both are
    w / (s_min^2 + w) with s_min the smallest singular value of G (w relative to mean diag)."""
    exp = load_preset("ilc-norm-optimal")
    c = analyze(exp, points=300).learning
    dt, n = exp.rig.period_s, build_ilc(exp).samples
    spec = loopmodel.loop_spec(without_learning(exp).preset, dt)
    g = lifted_matrix(al.correction_impulse(exp.rig.plant, spec, dt, n), n)
    s = np.linalg.svd(g, compute_uv=False)
    w = 0.01 * float(np.mean(s * s))
    seen = s[s > 1e-9 * s[0]]  # the trial's last samples act after it ends: G nulls them
    assert c.value == pytest.approx(w / (seen[-1] ** 2 + w), rel=1e-6)
    assert c.norm == pytest.approx(c.value, rel=1e-6) and c.verdict == "monotone"


@pytest.mark.parametrize("preset", ILC_PRESETS + ("repetitive-ripple",))
def test_analyze_gives_the_loop_and_the_learning_condition(preset: str) -> None:
    a = analyze(load_preset(preset), points=300)
    assert a.covered and a.phase_margin_deg is not None and a.sensitivity_peak is not None and a.modes
    assert a.learning is not None and math.isfinite(a.learning.value)
    assert a.as_dict()["learning"]["verdict"] == a.learning.verdict
    assert "learning (" in format_analysis(a)


def test_pd_ilc_learns_for_20_trials_but_its_lifted_map_diverges() -> None:
    """Lab 12a's Q leaves one eigenvalue of Q (I - L G) just above 1: the error falls for 20
    trials, then grows (predicted from rest: trial 19 below trial 0 / 300, trial 500 above 10x trial 19)."""
    c = analyze(load_preset("ilc-pd"), points=300).learning
    assert c.verdict == "not convergent" and 1.0 < c.value < 1.01
    assert c.predicted_trial_rms[-1] < c.predicted_trial_rms[0] / 300.0


def test_the_preview_carries_the_learning_verdict() -> None:
    """The Tune preview of a velocity gain under the plug-in RC: the condition is the loop's
    (T_rc moves with the PI), a value the learning diverges with is flagged unstable."""
    exp = load_preset("repetitive-ripple", overrides=PLUG_IN)
    tunable = {"controller.velocity.kp": Bounds(min=0.0, max=0.2)}
    exp = replace(exp, preset=exp.preset.model_copy(update={"tunable": tunable}))
    got = preview(exp, {"controller.velocity.kp": 0.04}, "controller.velocity.kp", 0.004)
    assert got["current"]["learning"]["verdict"] == "converges" and got["current"]["stable"]
    assert got["proposed"]["learning"]["verdict"] == "not convergent" and got["unstable"]
    assert "learning condition" in prediction_text(got) and "not convergent" in prediction_text(got)


def test_analyze_command_prints_the_learning_condition() -> None:
    out = subprocess.run([sys.executable, "-m", "runtime.cli", "analyze", "ilc-norm-optimal"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "phase margin" in out.stdout and "-> MONOTONE" in out.stdout
    assert "predicted trial error RMS (from rest): 0.252" in out.stdout


def _summary(preset: str, *overrides: str) -> dict:
    code, summary = run_headless(preset, overrides=overrides, as_fast_as_possible=True, out=io.StringIO(),
                                 baseline=False)
    assert code == 0 and not summary["tripped"], summary["trips"]
    return summary["lesson_figures"]


@pytest.mark.slow
@pytest.mark.parametrize("preset", ILC_PRESETS)
def test_every_trial_measured_agrees_with_its_prediction(preset: str) -> None:
    got = _summary(preset)
    trials = got["trial_error_rms_rad"]
    assert len(trials["measured"]) == 20 and trials["predicted_on"] == "the plant of rig sim-paper"
    np.testing.assert_allclose(trials["measured"], trials["predicted"], rtol=1e-6)
    assert got["improvement"]["measured"] == pytest.approx(got["improvement"]["predicted"], rel=1e-6)


@pytest.mark.slow
def test_pd_ilc_past_its_condition_grows_again_in_a_long_run() -> None:
    """Lab 12a's radius 1.003: over 150 trials the measured error is least near trial 50
    (7.2e-4 rad) and grows after it (7.6e-4 at trial 149), trial by trial as predicted."""
    trials = _summary("ilc-pd", "ilc.trials=150", "duration_s=150")["trial_error_rms_rad"]
    measured = np.array(trials["measured"])
    assert len(measured) == 150 and 20 < int(np.argmin(measured)) < 100
    assert measured[-1] > 1.05 * measured.min()
    np.testing.assert_allclose(measured, trials["predicted"], rtol=1e-6)


@pytest.mark.slow
def test_a_learning_gain_that_breaks_the_condition_diverges_as_predicted() -> None:
    """kp = 3 learns 3 times the error where T is near 1: |1 - 3| = 2 per trial (the run
    trips in its third trial; two trials show it)."""
    overrides = ("ilc.kp=3.0", "ilc.trials=2", "duration_s=2")
    a = analyze(load_preset("ilc-pd", overrides=overrides), points=300)
    assert a.learning.verdict == "not convergent" and not a.stable
    trials = _summary("ilc-pd", *overrides)["trial_error_rms_rad"]
    assert trials["measured"][1] > 1.9 * trials["measured"][0]
    np.testing.assert_allclose(trials["measured"], trials["predicted"], rtol=5e-3)


@pytest.mark.slow
def test_a_plug_in_rc_past_its_condition_grows_slowly_as_predicted() -> None:
    """lead 5: the condition is 1.03 at 208 rad/s; the periodic error over 50-60 s is larger
    than over 10-14 s (seen: 10 % larger), measured and predicted alike."""
    late = ("repetitive.lead_samples=5", "duration_s=60", "lesson.1.from_s=50", "lesson.1.to_s=60")
    exp = load_preset("repetitive-ripple", overrides=PLUG_IN[:2] + late)
    assert analyze(exp, points=300).learning.verdict == "not convergent"
    early = _summary("repetitive-ripple", *PLUG_IN[:2], "repetitive.lead_samples=5")["periodic_error_after_rad_s"]
    grown = _summary("repetitive-ripple", *PLUG_IN[:2], *late)["periodic_error_after_rad_s"]
    assert grown["measured"] > 1.05 * early["measured"] and grown["predicted"] > 1.05 * early["predicted"]


@pytest.mark.slow
def test_lab_11_periodic_error_before_and_with_the_plug_in_rc() -> None:
    harmonic, plug_in = _summary("repetitive-ripple"), _summary("repetitive-ripple", *PLUG_IN)
    before = harmonic["periodic_error_before_rad_s"]
    assert before["measured"] == pytest.approx(before["predicted"], rel=0.01)
    after = plug_in["periodic_error_after_rad_s"]
    assert after["measured"] == pytest.approx(after["predicted"], rel=0.03)
    assert "not their dependence on the run's own error" in before["predicted_on"]
    residue = harmonic["periodic_error_after_rad_s"]  # the side bands the linear model leaves out
    assert residue["predicted"] < 1e-3 * residue["measured"] < 1e-3 * before["measured"]
