"""Frequencies and time constants the rig's loop cannot realise are refused at load time
(runtime.config.sampling_rules): just inside each limit a preset loads, at the limit it is
refused with the file, the field path and the allowed range. Rigs here run at 1 kHz
(Nyquist 500 Hz, 3141.59 rad/s) unless a test says otherwise."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from runtime.config.load import presets_dir
from runtime.presets import load_preset
from runtime.errors import ConfigError

RIGS = presets_dir() / "rigs"
PI_KHZ = math.pi * 1000.0  # rad/s, the Nyquist frequency at period_s 0.001


def refused(preset: str | Path, overrides: list[str] = (), rig: Path | None = None) -> str:
    with pytest.raises(ConfigError) as info:
        load_preset(preset, rig=rig, overrides=list(overrides))
    return "\n".join(info.value.problems)


def assert_named(text: str, preset: str | Path, field: str, allowed: str) -> None:
    path = preset if isinstance(preset, Path) else presets_dir() / f"{preset}.yaml"
    lines = [line for line in text.splitlines() if f": {field}: " in line]
    assert lines, text
    assert lines[0].startswith(f"{path}: "), lines[0]
    assert f"(allowed: {allowed})" in lines[0], lines[0]


def variant(tmp_path: Path, name: str, old: str, new: str) -> Path:
    """A copy of a shipped preset with one edit, its rig named by path."""
    text = (presets_dir() / f"{name}.yaml").read_text()
    assert old in text
    rig = text.split("\nrig: ", 1)[1].split()[0]
    path = tmp_path / f"{name}.yaml"
    path.write_text(text.replace(old, new).replace(f"\nrig: {rig}", f"\nrig: {RIGS / rig}.yaml"))
    return path


def slow_rig(tmp_path: Path, period_s: float) -> Path:
    """sim-paper at another loop period."""
    path = tmp_path / "sim-slow.yaml"
    path.write_text((RIGS / "sim-paper.yaml").read_text().replace("name: sim-paper", "name: sim-slow")
                    .replace("period_s: 0.001", f"period_s: {period_s}"))
    return path


# ------------------------------------------------------------------ --set overrides

# (preset, --set assignments that lead to the field, the field, just below, at the limit, allowed)
SET_CASES = [
    ("lowpass-noise", [], "controller.torque_filter.cutoff_hz", "499.99", "500.0", "below 500 Hz"),
    ("lowpass-noise", ["controller.feedback_filter.type=lowpass2"], "controller.feedback_filter.cutoff_hz",
     "499.99", "500.0", "below 500 Hz"),
    ("notch-prefilter", [], "prefilter.frequency_hz", "499.99", "500.0", "below 500 Hz"),
    ("notch-control", [], "control_filter.frequency_hz", "499.99", "500.0", "below 500 Hz"),
    ("velocity-pi", ["measurement_filter.type=lowpass2"], "measurement_filter.cutoff_hz",
     "499.99", "500.0", "below 500 Hz"),
    ("ilc-model", [], "ilc.q_cutoff_hz", "499.99", "500.0", "below 500 Hz"),
    ("ilc-pd", [], "controller.position.kp", "1999.9", "2000.0", "below 2000 1/s"),
    ("hinf-mixed", [], "robust.control_rolloff_rad_s", "3141.59", "3141.6", "below 3141.593 rad/s"),
    ("notch-prefilter", [], "lesson.0.above_rad_s", "3141.59", "3141.6", "below 3141.593 rad/s"),
    ("lqr-observer", [], "lesson.2.above_rad_s", "3141.59", "3141.6", "below 3141.593 rad/s"),
    ("shaper-zv", ["shaper.damping=0.0"], "shaper.frequency_hz", "499.99", "500.0", "below 500 Hz"),
]


@pytest.mark.parametrize("preset, setup, field, below, at, allowed", SET_CASES, ids=lambda v: str(v))
def test_set_just_below_the_limit_loads_and_at_it_is_refused(
        preset: str, setup: list[str], field: str, below: str, at: str, allowed: str) -> None:
    exp = load_preset(preset, overrides=[*setup, f"{field}={below}"])
    assert str(exp.overrides[-1][1]) == below
    assert_named(refused(preset, [*setup, f"{field}={at}"]), preset, field, allowed)
    assert_named(refused(preset, [*setup, f"{field}=1e4"] if "lesson" not in field else
                         [*setup, f"{field}=1e5"]), preset, field, allowed)


def test_a_shaper_is_judged_by_its_damped_design_frequency() -> None:
    # 520 Hz designed 4 % low is 499.2 Hz; at damping 0.3 a 520 Hz mode rings at 496 Hz
    load_preset("shaper-zv", overrides=["shaper.frequency_hz=520.0", "shaper.damping=0.0",
                                        "shaper.frequency_error=-0.04"])
    load_preset("shaper-zv", overrides=["shaper.frequency_hz=520.0", "shaper.damping=0.3"])
    text = refused("shaper-zv", ["shaper.frequency_hz=520.0", "shaper.damping=0.2"])  # 509.5 Hz
    assert "damped design frequency 509.49" in text
    assert_named(text, "shaper-zv", "shaper.frequency_hz", "below 500 Hz")


def test_lowpass1_and_the_encoder_filter_are_exact_at_any_cutoff() -> None:
    # ZOH: a = 1 - exp(-2 pi fc dt) stays in (0, 1), so no Nyquist rule (lowpass-noise uses 2 kHz)
    load_preset("lowpass-noise", overrides=["controller.feedback_filter.cutoff_hz=5000.0",
                                            "controller.velocity_source.cutoff_hz=5000.0"])


def test_only_the_filters_own_nyquist_line_is_given() -> None:
    text = refused("notch-prefilter", ["prefilter.frequency_hz=700.0"])
    assert len(text.splitlines()) == 1 and "prewarp" not in text  # not the notch builder's error again


# ------------------------------------------------------------------ edited files


def test_biquad_zero_and_pole_frequencies(tmp_path: Path) -> None:
    old = "control_filter: {type: notch, frequency_hz: 41.86, depth_damping: 0.02, width_damping: 1.0}"

    def biquad(zero_hz: float, pole_hz: float) -> Path:
        return variant(tmp_path, "notch-control", old, f"control_filter: {{type: biquad, zero_frequency_hz: "
                       f"{zero_hz}, zero_damping: 0.02, pole_frequency_hz: {pole_hz}, pole_damping: 0.7}}")

    load_preset(biquad(41.86, 499.99))
    load_preset(biquad(499.99, 60.0))
    path = biquad(41.86, 500.0)
    assert_named(refused(path), path, "control_filter.pole_frequency_hz", "below 500 Hz")
    path = biquad(500.0, 60.0)
    assert_named(refused(path), path, "control_filter.zero_frequency_hz", "below 500 Hz")


def test_pole_placement_pairs_by_their_damped_frequency(tmp_path: Path) -> None:
    def poles(pair_hz: float) -> Path:
        return variant(tmp_path, "lqr-observer", "  type: lqr\n",
                       f"  type: poles\n  poles: [{{frequency_hz: 10.0, damping: 0.7}}, {{frequency_hz: {pair_hz}, "
                       "damping: 0.6}, {frequency_hz: 3000.0, damping: 1.0}, {frequency_hz: 200.0, damping: 1.0}]\n")

    load_preset(poles(624.99))  # damped 0.8 * 624.99 = 499.99 Hz; the real pole at 3 kHz is no problem
    path = poles(625.0)
    text = refused(path)
    assert "damped frequency 500 Hz at damping 0.6" in text
    assert_named(text, path, "state_feedback.poles.1.frequency_hz", "below 500 Hz")


def test_repetitive_harmonics(tmp_path: Path) -> None:
    load_preset("repetitive-ripple", overrides=["repetitive.orders.2=500", "repetitive.period_s=1.0001"])
    text = refused("repetitive-ripple", ["repetitive.orders.2=500"])  # 500 per second: 500 Hz
    assert "harmonic at 500 Hz of period_s 1 s" in text
    assert_named(text, "repetitive-ripple", "repetitive.orders.2", "below 500 Hz")


def test_plug_in_repetitive_needs_four_samples_and_its_lead_within_them() -> None:
    plug_in = ["repetitive.type=plug_in", "repetitive.gain=0.02"]
    load_preset("repetitive-ripple", overrides=[*plug_in, "repetitive.period_s=0.004", "repetitive.lead_samples=2"])
    text = refused("repetitive-ripple", [*plug_in, "repetitive.period_s=0.003"])
    assert_named(text, "repetitive-ripple", "repetitive.period_s", "at least 0.004 s")
    text = refused("repetitive-ripple", [*plug_in, "repetitive.period_s=0.004", "repetitive.lead_samples=3"])
    assert_named(text, "repetitive-ripple", "repetitive.lead_samples", "at most 2")


def test_robust_bandwidth_on_a_slower_rig(tmp_path: Path) -> None:
    rig = slow_rig(tmp_path, 0.002)  # Nyquist 1570.8 rad/s, below the schema's 2000
    load_preset("hinf-mixed", rig=rig, overrides=["robust.bandwidth_rad_s=1570.79"])
    text = refused("hinf-mixed", ["robust.bandwidth_rad_s=1570.8"], rig=rig)
    assert "of rig sim-slow" in text
    assert_named(text, "hinf-mixed", "robust.bandwidth_rad_s", "below 1570.796 rad/s")


def test_a_tunable_frequency_may_not_reach_its_limit(tmp_path: Path) -> None:
    def bounds(max_kp: float) -> Path:
        return variant(tmp_path, "position-cascade", "controller.position.kp: {min: 0.0, max: 60.0}",
                       f"controller.position.kp: {{min: 0.0, max: {max_kp}}}")

    load_preset(bounds(1999.9))
    path = bounds(2000.0)
    assert_named(refused(path), path, "tunable.controller.position.kp.max", "below 2000 1/s")


def test_the_limits_follow_the_rig_period(tmp_path: Path) -> None:
    rig = slow_rig(tmp_path, 0.004)  # Nyquist 125 Hz, position kp below 500 1/s
    load_preset("lowpass-noise", rig=rig, overrides=["controller.torque_filter.cutoff_hz=124.9"])
    text = refused("lowpass-noise", ["controller.torque_filter.cutoff_hz=125.0"], rig=rig)
    assert_named(text, "lowpass-noise", "controller.torque_filter.cutoff_hz", "below 125 Hz")
    text = refused("ilc-pd", ["controller.position.kp=500.0"], rig=rig)
    assert_named(text, "ilc-pd", "controller.position.kp", "below 500 1/s")


def test_disturbance_observer_delay_within_one_period(tmp_path: Path) -> None:
    load_preset("dob-disturbance", rig=slow_rig(tmp_path, 0.00075))  # the plant's delay is 0.75 ms
    text = refused("dob-disturbance", rig=slow_rig(tmp_path, 0.0005))
    assert "network_delay_s 0.00075 s of rig sim-slow" in text
    assert_named(text, "dob-disturbance", "disturbance_observer", "network_delay_s <= 0.0005 s")


def test_every_problem_is_reported_at_once() -> None:
    text = refused("lowpass-noise", ["controller.torque_filter.cutoff_hz=600.0", "prefilter.type=notch",
                                     "prefilter.frequency_hz=700.0"])
    assert "controller.torque_filter.cutoff_hz: 600.0 Hz" in text and "prefilter.frequency_hz: 700.0 Hz" in text
