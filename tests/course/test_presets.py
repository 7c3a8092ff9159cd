"""Each course preset on the simulated rig, headless and as fast as possible: its lesson
metric is in the summary and shows the lesson with the thresholds of issue 7."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from runtime.headless import run_headless

pytestmark = pytest.mark.slow

_RUNS: dict[tuple[str, ...], dict] = {}


def lesson(preset: str, *overrides: str) -> dict:
    """The summary's lesson of one headless run (each preset and override set runs once)."""
    key = (preset, *overrides)
    if key not in _RUNS:
        code, summary = run_headless(preset, overrides=overrides, as_fast_as_possible=True, out=io.StringIO())
        assert code == 0 and not summary["tripped"], summary["trips"]
        _RUNS[key] = summary
    return _RUNS[key]["lesson"]


def test_lesson_is_written_to_the_summary_json(tmp_path: Path) -> None:
    code, _ = run_headless("collocated-pi", summary_path=tmp_path / "s.json", as_fast_as_possible=True,
                           out=io.StringIO())
    on_disk = json.loads((tmp_path / "s.json").read_text())
    assert code == 0 and set(on_disk["lesson"]) >= {"motor_steady_error_rad_s", "largest_stable_kp"}


def test_1_collocated_pi_rejects_the_load_torque_with_zero_steady_state_error() -> None:
    m = lesson("collocated-pi")
    assert m["disturbance_peak_error_rad_s"] > 0.1  # the load-torque step is felt ...
    assert abs(m["motor_steady_error_rad_s"]) < 0.01 and abs(m["load_steady_error_rad_s"]) < 0.01  # ... and rejected
    assert m["load_motor_difference_rms_rad_s"] < 0.01  # both sides move as one rigid body


def test_2_high_gain_paradox_load_oscillates_near_the_antiresonance() -> None:
    low, high = lesson("collocated-pi"), lesson("high-gain-paradox")
    low_summary, high_summary = _RUNS[("collocated-pi",)], _RUNS[("high-gain-paradox",)]
    assert high_summary["metrics"]["motor"]["rise_time_s"] < low_summary["metrics"]["motor"]["rise_time_s"] / 2
    assert abs(high["load_oscillation_rad_s"] - 119.0) / 119.0 < 0.10
    assert abs(high["model_mode_near_antiresonance_rad_s"] - 119.0) / 119.0 < 0.10
    assert high["load_disturbance_peak_rad_s"] > high["motor_disturbance_peak_rad_s"]  # the load swings
    assert high["model_least_damped_mode_damping"] < low["flexible_mode_damping"] / 3  # near instability
    del low_summary


def test_3_non_collocated_tolerates_far_less_gain_and_adds_no_damping() -> None:
    col, non = lesson("collocated-pi"), lesson("non-collocated")
    assert non["largest_stable_kp"] < col["largest_stable_kp"] / 5
    assert non["best_flexible_damping"] < 0.03 < 0.2 < col["best_flexible_damping"]
    assert abs(non["load_steady_error_rad_s"]) < 0.05


def test_4_lowpass_filters_cut_torque_noise_of_the_quantized_encoder() -> None:
    filtered = lesson("lowpass-noise")
    raw = lesson("lowpass-noise", "controller.feedback_filter=null", "controller.torque_filter=null")
    assert filtered["torque_noise_rms_nm"] < 0.75 * raw["torque_noise_rms_nm"]
    assert raw["torque_noise_rms_nm"] > 1e-3  # quantization noise is there to cut
    assert filtered["flexible_mode_damping"] < raw["flexible_mode_damping"]  # the price: phase lag


def test_5_notch_prefilter_removes_step_vibration_but_not_disturbance_ringing() -> None:
    with_notch, without = lesson("notch-prefilter"), lesson("notch-prefilter", "prefilter=null")
    assert with_notch["step_residual_vibration_rad"] <= 0.2 * without["step_residual_vibration_rad"]
    assert with_notch["disturbance_vibration_rad"] == pytest.approx(without["disturbance_vibration_rad"], rel=1e-6)


def test_5_notch_control_filter_loses_controllability_of_the_flexible_mode() -> None:
    with_notch, without = lesson("notch-control"), lesson("notch-control", "control_filter=null")
    assert with_notch["step_residual_vibration_rad"] <= 0.2 * without["step_residual_vibration_rad"]
    assert with_notch["disturbance_vibration_rad"] >= without["disturbance_vibration_rad"]  # still oscillatory
    assert with_notch["disturbance_ringing_damping"] < 0.05  # near the open loop's 0.02
    assert with_notch["flexible_mode_damping"] == pytest.approx(0.02, abs=0.005)


@pytest.mark.parametrize("kind", ["zv", "zvd", "ei"])
def test_6_shapers_remove_95_percent_of_residual_vibration(kind: str) -> None:
    unshaped = lesson("shaper-zv", "shaper=null")["residual_vibration_rad"]
    assert lesson(f"shaper-{kind}")["residual_vibration_rad"] <= 0.05 * unshaped


@pytest.mark.parametrize("error", ["0.2", "-0.2"])
def test_6_zvd_and_ei_are_robust_to_a_20_percent_frequency_error(error: str) -> None:
    off = {k: lesson(f"shaper-{k}", f"shaper.frequency_error={error}")["residual_vibration_rad"] for k in ("zv", "zvd", "ei")}
    assert off["zvd"] < off["zv"] and off["ei"] < off["zv"]


def test_7_feedforward_tracks_the_load_ten_times_better_than_feedback_alone() -> None:
    ff = lesson("feedforward-snap")["load_tracking_error_rms_rad"]
    assert ff * 10 <= lesson("feedforward-snap", "feedforward=null")["load_tracking_error_rms_rad"]
    # also against the cascade with its own rigid-body accel feedforward
    rigid = lesson("feedforward-snap", "feedforward=null", "controller.position.accel_feedforward=1.0")
    assert ff * 10 <= rigid["load_tracking_error_rms_rad"]


def test_8_lqr_with_kalman_observer_damps_the_flexible_mode_to_half() -> None:
    lqr, pi = lesson("lqr-observer"), lesson("collocated-pi")
    assert lqr["design_min_damping"] >= 0.5  # every oscillatory regulator and observer pole
    assert lqr["twist_ringing_damping"] >= 0.4  # measured on the simulated twist after the load step
    assert pi["flexible_mode_damping"] < 0.25  # what the PI of lab 1 achieves
    assert abs(lqr["motor_steady_error_rad_s"]) < 1e-3  # integral action and the load-torque state


def test_9_disturbance_observer_halves_the_peak_velocity_error() -> None:
    dob, alone = lesson("dob-disturbance"), lesson("dob-disturbance", "disturbance_observer=null")
    assert dob["disturbance_peak_error_rad_s"] <= 0.5 * alone["disturbance_peak_error_rad_s"]
    assert abs(dob["motor_steady_error_rad_s"]) < 0.01


@pytest.mark.parametrize("preset", ["ilc-pd", "ilc-model"])
def test_12_ilc_reduces_the_tracking_error_100_times_in_20_trials(preset: str) -> None:
    m = lesson(preset)
    trials = m["trial_error_rms_rad"]
    assert len(trials) == 20
    assert trials[0] >= 100 * trials[-1] and m["improvement"] >= 100
    assert trials[1] < trials[0] / 3  # learning starts at once


def test_12_model_based_ilc_learns_faster_than_pd_type() -> None:
    pd, model = lesson("ilc-pd")["trial_error_rms_rad"], lesson("ilc-model")["trial_error_rms_rad"]
    assert model[1] < pd[1] / 5


def test_13_resonance_ratio_low_r_underdamped_high_r_sluggish_optimum_near_2() -> None:
    m = lesson("resonance-ratio")
    rows = {row["r"]: row for row in m["variants"]}
    assert rows[1.3]["bandwidth_rad_s"] is None  # the recipe cannot damp r = 1.3 enough
    assert rows[1.3]["best_damping"] < 0.25 <= rows[2.0]["best_damping"]
    bandwidths = [row["bandwidth_rad_s"] for row in m["variants"] if row["bandwidth_rad_s"] is not None]
    assert bandwidths == sorted(bandwidths, reverse=True)  # beyond the optimum every larger r is slower
    assert rows[4.0]["bandwidth_rad_s"] < rows[2.0]["bandwidth_rad_s"] / 3
    assert 1.5 <= m["optimum_r"] <= 2.5


def test_11_repetitive_control_cuts_the_periodic_velocity_error_ten_times() -> None:
    rc, alone = lesson("repetitive-ripple"), lesson("repetitive-ripple", "repetitive=null")
    assert rc["periodic_error_after_rad_s"] * 10 <= alone["periodic_error_after_rad_s"]
    assert rc["periodic_error_before_rad_s"] == pytest.approx(alone["periodic_error_before_rad_s"])  # off until 2 s
    plug_in = lesson("repetitive-ripple", "repetitive.type=plug_in", "repetitive.gain=0.02", "repetitive.lead_samples=5")
    assert plug_in["periodic_error_after_rad_s"] < 0.5 * alone["periodic_error_after_rad_s"]


def test_10_two_motors_move_without_twisting_and_damp_the_disturbance() -> None:
    both, one = lesson("mimo-two-motors"), lesson("mimo-two-motors", "mimo=null")
    assert both["step_twist_vibration_rad"] < 0.01 * one["step_twist_vibration_rad"]
    assert both["disturbance_twist_vibration_rad"] < 0.6 * one["disturbance_twist_vibration_rad"]
    assert abs(both["load_steady_error_rad_s"]) < 0.01


def test_8_pole_placement_alternative_keeps_the_damping() -> None:
    m = lesson("lqr-observer", "state_feedback.type=poles")
    assert m["design_min_damping"] >= 0.5 and m["twist_ringing_damping"] >= 0.4
    assert abs(m["motor_steady_error_rad_s"]) < 1e-3
