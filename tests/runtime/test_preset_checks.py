"""runtime.presets.load_preset: config's checks (runtime.config.load.check_against_rig), the
identification's and the course's, in the order a user has always read them."""

from __future__ import annotations

from pathlib import Path

import pytest

from runtime.config.load import check_against_rig, presets_dir, read_experiment, read_checked_experiment
from runtime.errors import ConfigError
from runtime.presets import load_preset, preset_problems

MIXED = ("safety.overspeed_rad_s=1e6", "duration_s=0.5", "safety.following_error_min_rad=99")
"""A hard limit (config), an excitation longer than the run (identification), an interlock
setting (config's safety rules): the identification's line stands between config's."""


def test_an_identification_problem_stands_between_config_problems() -> None:
    with pytest.raises(ConfigError) as err:
        load_preset("identify-multisine", overrides=MIXED)
    assert [line.split(": ")[1] for line in err.value.problems] == [
        "safety.overspeed_rad_s", "duration_s", "safety.following_error_min_rad"]


def test_config_alone_sees_only_its_own_problems() -> None:
    with pytest.raises(ConfigError) as err:
        read_checked_experiment("identify-multisine", overrides=MIXED)
    assert [line.split(": ")[1] for line in err.value.problems] == [
        "safety.overspeed_rad_s", "safety.following_error_min_rad"]


@pytest.mark.parametrize("path", sorted(presets_dir().glob("*.yaml")), ids=lambda p: p.stem)
def test_load_preset_keeps_every_config_problem_in_its_order(path: Path) -> None:
    exp = read_experiment(path, overrides=("safety.torque_limit_nm=9",))
    config = check_against_rig(exp.preset, exp.rig, str(exp.preset_path))
    full = preset_problems(exp.preset, exp.rig, exp.preset_path)
    assert config and [line for line in full if line in config] == config


def test_check_notes_a_pid_filter_that_a_replacing_section_leaves_out() -> None:
    """lqr-observer's torque filter acts in its PI baseline only: `check` says so, and says
    nothing of the kind where the filter is in the run's loop."""
    import subprocess
    import sys

    def check(*args: str) -> str:
        done = subprocess.run([sys.executable, "-m", "runtime", "check", *args], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        return done.stdout

    assert ("note: controller.torque_filter acts only with state_feedback: null (a baseline)"
            in check("lqr-observer"))
    assert "note:" not in check("lqr-observer", "--set", "state_feedback=null")
    assert "note:" not in check("velocity-pi")
