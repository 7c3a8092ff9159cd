"""Course sections that cannot work are refused at load time, naming file and field."""

from __future__ import annotations

from pathlib import Path

import pytest

from runtime.config.load import presets_dir
from runtime.errors import ConfigError
from runtime.presets import load_preset


def _variant(tmp_path: Path, name: str, old: str, new: str) -> Path:
    text = (presets_dir() / f"{name}.yaml").read_text()
    assert old in text
    path = tmp_path / f"{name}.yaml"
    path.write_text(text.replace(old, new).replace("rig: sim-paper", f"rig: {presets_dir() / 'rigs' / 'sim-paper.yaml'}"))
    return path


def test_feedforward_refuses_a_profile_not_smooth_to_the_snap(tmp_path: Path) -> None:
    path = _variant(tmp_path, "feedforward-snap", "{type: polynomial, at_s: 0.1, distance: 3.0, duration_s: 0.3}",
                    "{type: scurve, at_s: 0.1, distance: 3.0, max_rate: 20.0, max_accel: 200.0, max_jerk: 20000.0}")
    with pytest.raises(ConfigError) as err:
        load_preset(path)
    assert any("reference" in line and "snap" in line and str(path) in line for line in err.value.problems)


def test_unknown_lesson_channel_and_notch_above_nyquist(tmp_path: Path) -> None:
    path = _variant(tmp_path, "notch-prefilter", "frequency_hz: 43.315", "frequency_hz: 700.0")
    path.write_text(path.read_text().replace("signal: shaft.twist_rad", "signal: shaft.twist", 1))
    with pytest.raises(ConfigError) as err:
        load_preset(path)
    text = "\n".join(err.value.problems)
    assert "prefilter" in text and "Nyquist" in text
    assert "lesson.0.signal: unknown channel 'shaft.twist'" in text


def test_missing_model_file_is_named(tmp_path: Path) -> None:
    path = _variant(tmp_path, "feedforward-snap", "feedforward: {type: model_inverse}",
                    "feedforward: {type: model_inverse, model: no-such-model}")
    with pytest.raises(ConfigError, match="feedforward.model: .*no such model file"):
        load_preset(path)


def test_model_file_is_used_by_the_feedforward() -> None:
    experiment = load_preset("feedforward-snap", overrides=["feedforward.model=paper-model7"])
    assert experiment.preset.feedforward.model == "paper-model7"


def test_state_feedback_refuses_tunable_pid_gains(tmp_path: Path) -> None:
    path = _variant(tmp_path, "lqr-observer", "metrics: {from_s: 0.1",
                    "tunable:\n  controller.velocity.kp: {min: 0.0, max: 0.2}\nmetrics: {from_s: 0.1")
    with pytest.raises(ConfigError, match="tunable.controller.velocity.kp: state_feedback replaces the velocity PID"):
        load_preset(path)
