"""Rigs and presets: every shipped file is valid; every kind of bad input is refused
with the file, the field path and what is allowed."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from runtime.config.load import list_presets, load_rig, parse_assignment, presets_dir
from runtime.presets import load_preset
from runtime.errors import ConfigError

PRESETS = sorted(presets_dir().glob("*.yaml"))
RIGS = sorted((presets_dir() / "rigs").glob("*.yaml"))


@pytest.mark.parametrize("path", PRESETS, ids=lambda p: p.stem)
def test_every_shipped_preset_is_valid(path: Path) -> None:
    exp = load_preset(path)
    assert exp.preset.name == path.stem
    assert exp.preset.description


@pytest.mark.parametrize("path", RIGS, ids=lambda p: p.stem)
def test_every_shipped_rig_is_valid(path: Path) -> None:
    rig, _, _ = load_rig(path)
    assert rig.name == path.stem


def test_shipped_presets_include_the_core_two() -> None:
    names = {name for _, name, _ in list_presets()}
    assert {"velocity-pi", "position-cascade"} <= names


def test_default_rig_is_the_paper_plant() -> None:
    rig, _, _ = load_rig("sim-paper")
    reference = yaml.safe_load((presets_dir() / "models" / "paper-model7.yaml").read_text())["two_mass"]
    for field, value in reference.items():
        assert getattr(rig.plant, field) == value, field
    assert rig.period_s == 0.001
    assert rig.plant.resonance_ratio == pytest.approx(2.21, abs=0.005)


def write_preset(tmp_path: Path, edit: dict, rig: str | None = None) -> Path:
    data = yaml.safe_load((presets_dir() / "velocity-pi.yaml").read_text())
    for dotted, value in edit.items():
        node = data
        *parents, last = dotted.split(".")
        for p in parents:
            node = node[p]
        if value is DELETE:
            del node[last]
        else:
            node[last] = value
    data["rig"] = rig or str(presets_dir() / "rigs" / "sim-paper.yaml")
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


DELETE = object()

# (edit, field path expected in the message, words expected in the message)
BAD_PRESETS = [
    ({"controller.velocity.kpp": 1.0}, "controller.velocity.kpp", "Extra inputs"),
    ({"controller.velocity.kp": "fast"}, "controller.velocity.kp", "valid number"),
    ({"controller.velocity.kp": float("nan")}, "controller.velocity.kp", "finite"),
    ({"controller.velocity.kp": float("inf")}, "controller.velocity.kp", "finite"),
    ({"controller.velocity.kp": -1.0}, "controller.velocity.kp", "greater than or equal to 0"),
    ({"controller.velocity.kp": 1e9}, "controller.velocity.kp", "less than or equal"),
    ({"duration_s": 0}, "duration_s", "greater than 0"),
    ({"duration_s": True}, "duration_s", "valid number"),
    ({"reference.type": "wobble"}, "reference", "step"),
    ({"kind": "torque"}, "kind", "'velocity', 'position'"),
    ({"description": DELETE}, "description", "Field required"),
    ({"tunable": {"controller.velocity.kp": {"min": 1.0, "max": 0.5}}}, "tunable", "must not exceed"),
    ({"tunable": {"controller.velocity.kp": {"min": 0.5, "max": 1.0}}}, "tunable.controller.velocity.kp", "outside"),
    ({"tunable": {"duration_s": {"min": 0, "max": 5}}}, "tunable.duration_s", "cannot be tuned live"),
    ({"tunable": {"controller.position.kp": {"min": 0, "max": 5}}}, "tunable.controller.position.kp", "no such parameter"),
    ({"safety": {"overspeed_rad_s": 1000.0}}, "safety.overspeed_rad_s", "hard limit"),
    ({"kind": "position"}, "(top level)", "needs controller type 'cascade'"),
]


@pytest.mark.parametrize("edit, field, words", BAD_PRESETS, ids=[b[1] + ":" + b[2] for b in BAD_PRESETS])
def test_bad_preset_refused_with_file_field_and_allowed(tmp_path: Path, edit: dict, field: str, words: str) -> None:
    path = write_preset(tmp_path, edit)
    with pytest.raises(ConfigError) as info:
        load_preset(path)
    message = str(info.value)
    assert str(path) in message
    assert field in message
    assert words in message


def test_missing_rig_is_refused_naming_the_rigs(tmp_path: Path) -> None:
    path = write_preset(tmp_path, {}, rig="no-such-rig")
    with pytest.raises(ConfigError, match="no such rig file.*sim-paper"):
        load_preset(path)


def test_missing_preset_file() -> None:
    with pytest.raises(ConfigError, match="no such preset"):
        load_preset("does-not-exist")


def test_yaml_syntax_error_names_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: x\ncontroller: [unclosed\n")
    with pytest.raises(ConfigError, match=r"broken.yaml:\d+:\d+: not valid YAML"):
        load_preset(path)


def test_yaml_is_read_with_a_safe_loader(tmp_path: Path) -> None:
    path = tmp_path / "evil.yaml"
    path.write_text("name: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_preset(path)


def test_yaml12_exponent_floats_are_numbers(tmp_path: Path) -> None:
    rig = yaml.safe_load((presets_dir() / "rigs" / "sim-paper.yaml").read_text())
    text = (presets_dir() / "rigs" / "sim-paper.yaml").read_text().replace(
        "motor_inertia_kg_m2: 2.7846e-4", "motor_inertia_kg_m2: 27846e-8")
    path = tmp_path / "sim-paper.yaml"
    path.write_text(text)
    loaded, _, _ = load_rig(path)
    assert loaded.plant.motor_inertia_kg_m2 == pytest.approx(rig["plant"]["motor_inertia_kg_m2"])


@pytest.mark.parametrize("assignment, field, words", [
    ("controller.velocity.kp=.nan", "controller.velocity.kp", "finite"),
    ("controller.velocity.kp=-.inf", "controller.velocity.kp", "finite"),
    ("controller.velocity.kp=abc", "controller.velocity.kp", "valid number"),
    ("controller.velocity.gain=1", "controller.velocity.gain", "Extra inputs"),
    ("duration_s=1e9", "duration_s", "less than or equal"),
])
def test_bad_set_values_refused(assignment: str, field: str, words: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_preset("velocity-pi", overrides=[assignment])
    assert field in str(info.value) and words in str(info.value) and "--set" in str(info.value)


@pytest.mark.parametrize("text", ["kp", "=1", "a.b={x: 1}", "a.b=[1, 2]"])
def test_malformed_set_syntax(text: str) -> None:
    with pytest.raises(ConfigError, match="--set"):
        parse_assignment(text)


def test_set_values_are_applied_and_kept() -> None:
    exp = load_preset("velocity-pi", overrides=["controller.velocity.kp=0.05", "duration_s=1.5"])
    assert exp.preset.controller.velocity.kp == 0.05
    assert exp.preset.duration_s == 1.5
    assert dict(exp.overrides) == {"controller.velocity.kp": 0.05, "duration_s": 1.5}


def test_rig_override_replaces_the_presets_rig(tmp_path: Path) -> None:
    text = (presets_dir() / "rigs" / "sim-paper.yaml").read_text().replace("name: sim-paper", "name: other")
    (tmp_path / "other.yaml").write_text(text)
    exp = load_preset("velocity-pi", rig=tmp_path / "other.yaml")
    assert exp.rig.name == "other"


def test_unknown_flywheel_refused(tmp_path: Path) -> None:
    text = (presets_dir() / "rigs" / "sim-paper.yaml").read_text().replace("flywheel: null", "flywheel: huge")
    path = tmp_path / "rig.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match="plant: flywheel 'huge' is not in flywheels_kg_m2 \\(large, small\\)"):
        load_rig(path)


def test_invalid_preset_listed_with_its_problem(tmp_path: Path) -> None:
    (tmp_path / "broken.yaml").write_text("name: broken\n")
    (found,) = list_presets(tmp_path)
    assert found[1] == "broken" and found[2].startswith("INVALID")
