"""Demo files are refused as strictly as presets: the file, the field and what is allowed."""

from __future__ import annotations

from pathlib import Path

import pytest

from runtime.cli import main
from runtime.demo.headless import unattended_problems
from runtime.demo.schema import list_demos, load_demo
from runtime.errors import ConfigError


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "d.yaml"
    path.write_text(text)
    return path


GOOD = """name: d
description: a demo
unattended: true
steps:
  - preset: velocity-pi
    set: {duration_s: 1.0}
"""


def problems(path: Path, **kwargs) -> list[str]:
    with pytest.raises(ConfigError) as info:
        load_demo(path, **kwargs)
    return info.value.problems


def test_the_shipped_demos_load() -> None:
    names = {name for _, name, description in list_demos() if not description.startswith("INVALID")}
    assert {"open-day", "lecture-1"} <= names
    for name in ("open-day", "lecture-1"):
        loaded = load_demo(name)
        assert loaded.rig.name == "sim-paper"
        assert all(exp.preset.name for exp in loaded.experiments)


def test_the_open_day_loop_shows_each_lesson_with_and_without_its_cure() -> None:
    loaded = load_demo("open-day")
    steps = [(exp.preset.name, dict(step.set)) for exp, step in zip(loaded.experiments, loaded.demo.steps)]
    assert ("notch-prefilter", {"prefilter": None}) in steps and ("notch-prefilter", {}) in steps
    assert ("shaper-zv", {"shaper": None}) in steps and ("shaper-zv", {}) in steps
    assert loaded.experiments[steps.index(("notch-prefilter", {"prefilter": None}))].preset.prefilter is None
    assert loaded.demo.repeat == "forever" and loaded.demo.duty is not None


def test_a_good_file_with_overrides(tmp_path: Path) -> None:
    loaded = load_demo(write(tmp_path, GOOD))
    assert loaded.experiments[0].preset.duration_s == 1.0
    assert unattended_problems(loaded) == []


@pytest.mark.parametrize("text, words", [
    (GOOD + "colour: red\n", "colour: Extra inputs are not permitted"),
    (GOOD.replace("description: a demo\n", ""), "description: Field required"),
    (GOOD.replace("steps:", "repeat: 0\nsteps:"), "repeat"),
    (GOOD.replace("steps:", "repeat: always\nsteps:"), "repeat"),
    (GOOD.replace("steps:", "rest_s: -1\nsteps:"), "rest_s: Input should be greater than or equal to 0"),
    (GOOD.replace("steps:", "duty: {moving_s_per_hour: 0}\nsteps:"), "duty.moving_s_per_hour"),
    ("name: d\ndescription: x\nsteps: []\n", "steps: List should have at least 1 item"),
    (GOOD.replace("    set:", "    pause_s: .nan\n    set:"), "steps.0.pause_s"),
])
def test_a_bad_field_is_named(tmp_path: Path, text: str, words: str) -> None:
    lines = problems(write(tmp_path, text))
    assert any(str(tmp_path / "d.yaml") in line and words in line for line in lines), lines


def test_a_step_whose_preset_is_missing_names_the_step(tmp_path: Path) -> None:
    lines = problems(write(tmp_path, GOOD.replace("velocity-pi", "no-such-preset")))
    assert any("steps.0.preset 'no-such-preset'" in line and "no such preset" in line for line in lines), lines


def test_a_bad_override_names_the_step_and_the_field(tmp_path: Path) -> None:
    lines = problems(write(tmp_path, GOOD.replace("{duration_s: 1.0}", "{controller.velocity.kp: -1}")))
    assert any("steps.0.preset" in line and "controller.velocity.kp" in line for line in lines), lines


def test_steps_on_different_rigs_are_refused(tmp_path: Path) -> None:
    text = GOOD + "  - preset: lowpass-noise\n"  # lowpass-noise names sim-paper-quantized
    lines = problems(write(tmp_path, text))
    assert any("a demo runs on one rig" in line and "--rig" in line for line in lines), lines
    assert len(load_demo(write(tmp_path, text), rig="sim-paper").experiments) == 2


def test_a_step_longer_than_the_duty_limit_is_refused(tmp_path: Path) -> None:
    lines = problems(write(tmp_path, GOOD.replace("steps:", "duty: {moving_s_per_hour: 0.5}\nsteps:")))
    assert any("steps.0: runs 1 s, more than duty.moving_s_per_hour (0.5 s)" in line for line in lines), lines


def test_rounds_out_of_range_are_refused(tmp_path: Path) -> None:
    assert any("rounds" in line for line in problems(write(tmp_path, GOOD), rounds=0))


def test_headless_needs_unattended_and_a_rig_that_allows_it(tmp_path: Path) -> None:
    attended = load_demo(write(tmp_path, GOOD.replace("unattended: true", "unattended: false")))
    assert any("unattended: a headless demo plays with no operator" in p for p in unattended_problems(attended))
    bench = load_demo(write(tmp_path, GOOD), rig="ethercat-maxpos")
    assert any("allow_unattended: rig ethercat-maxpos does not allow" in p for p in unattended_problems(bench))


def test_the_command_line_refuses_with_exit_2_and_starts_nothing(tmp_path: Path, capsys) -> None:
    path = write(tmp_path, GOOD.replace("unattended: true", "unattended: false"))
    assert main(["demo", str(path), "--headless", "--as-fast-as-possible"]) == 2
    err = capsys.readouterr().err
    assert "nothing started" in err and "unattended" in err
    assert main(["demo", "lecture-1", "--headless", "--rounds", "0"]) == 2
