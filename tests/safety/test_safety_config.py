"""Interlock settings in rigs and presets: per-experiment settings only within the
rig's hard limits, missing physics refused, the safe YAML loader, effective limits."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from runtime.config.load import load_rig, presets_dir
from runtime.config.schema import Limits, SafetySettings
from runtime.errors import ConfigError
from runtime.presets import load_preset
from runtime.safety.supervisor import EffectiveLimits
from safety_bench import experiment

RIG = yaml.safe_load((presets_dir() / "rigs" / "sim-paper.yaml").read_text())


def write_rig(tmp_path: Path, changes: dict, drop: tuple[str, ...] = ()) -> Path:
    data = yaml.safe_load(yaml.safe_dump(RIG))
    for path, value in changes.items():
        section, key = path.split(".")
        data[section][key] = value
    for path in drop:
        section, key = path.split(".")
        del data[section][key]
    out = tmp_path / "rig.yaml"
    out.write_text(yaml.safe_dump(data))
    return out


def test_twist_limit_without_stiffness_is_refused(tmp_path: Path) -> None:
    path = write_rig(tmp_path, {}, drop=("plant.shaft_stiffness_nm_per_rad",))
    with pytest.raises(ConfigError, match="plant.shaft_stiffness_nm_per_rad: Field required"):
        load_rig(path)


def test_twist_limit_beyond_the_shaft_torque_limit_is_refused(tmp_path: Path) -> None:
    # k = 15.318 N*m/rad: 0.05 rad carries 0.766 N*m, beyond a 0.5 N*m shaft
    path = write_rig(tmp_path, {"limits.shaft_torque_limit_nm": 0.5})
    with pytest.raises(ConfigError) as caught:
        load_rig(path)
    assert "beyond limits.shaft_torque_limit_nm" in caught.value.problems[0]
    assert "at most 0.03264 rad" in caught.value.problems[0] and str(path) in caught.value.problems[0]
    load_rig(write_rig(tmp_path, {"limits.shaft_torque_limit_nm": 1.0}))  # 0.05 rad <= 1.0 / k


@pytest.mark.parametrize("changes, words", [
    ({"limits.position_min_rad": 2.0, "limits.position_max_rad": 1.0}, "must be below position_max_rad"),
    ({"limits.following_error_min_rad": 3.0, "limits.following_error_max_rad": 2.0}, "must not exceed"),
    ({"limits.overrun_trip_count": 0}, "greater than or equal to 1"),
    ({"limits.stall_trip_s": -0.1}, "greater than 0"),
    ({"limits.oscillation_growth": 1.0}, "greater than 1"),
])
def test_inconsistent_rig_limits_are_refused(tmp_path: Path, changes: dict, words: str) -> None:
    with pytest.raises(ConfigError, match=words):
        load_rig(write_rig(tmp_path, changes))


@pytest.mark.parametrize("rig_changes, sets, words", [
    ({}, ("safety.torque_limit_nm=0.8",), "exceeds the rig's hard limit"),
    ({}, ("safety.following_error_max_rad=9.0",), "exceeds the rig's hard limit"),
    ({"limits.position_min_rad": -10.0, "limits.position_max_rad": 10.0}, ("safety.position_min_rad=-20",),
     "below the rig's soft limit"),
    ({"limits.position_min_rad": -10.0, "limits.position_max_rad": 10.0}, ("safety.position_max_rad=20",),
     "above the rig's soft limit"),
    ({"limits.position_max_rad": 1.0}, ("safety.position_min_rad=2.0",), "leave no room"),
    ({}, ("safety.overspeed_rad_s=-5",), "greater than 0"),
    ({}, ("safety.heartbeat_timeout_s=.nan",), "finite number"),
])
def test_preset_settings_only_within_the_rig(tmp_path: Path, rig_changes: dict, sets: tuple, words: str) -> None:
    with pytest.raises(ConfigError, match=words):
        experiment(tmp_path, "velocity-pi", rig_changes, sets)


def test_preset_tightens_the_effective_limits() -> None:
    limits = Limits(torque_limit_nm=0.5, overspeed_rad_s=345.0, twist_limit_rad=0.05,
                    position_min_rad=-10.0, position_max_rad=10.0)
    eff = EffectiveLimits.of(limits, SafetySettings(position_min_rad=-2.0, position_max_rad=20.0,
                                                    following_error_max_rad=2.0))
    assert (eff.position_min_rad, eff.position_max_rad) == (-2.0, 10.0)
    assert eff.following_error_max_rad == 2.0


def test_yaml_is_read_with_the_safe_loader(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    preset = tmp_path / "evil.yaml"
    preset.write_text(f"name: !!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_preset(preset)
    assert not marker.exists()
