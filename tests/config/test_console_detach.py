"""`on_console_detach` (rig and preset): what a console does when its tmux/screen
session loses its last client; the preset's word, else the rig's, else safe_stop."""

from __future__ import annotations

import pytest

from runtime.config.load import read_experiment
from runtime.config.schema import console_detach_policy
from runtime.errors import ConfigError


def test_the_default_is_a_safe_stop() -> None:
    experiment = read_experiment("velocity-pi")
    assert experiment.rig.on_console_detach == "safe_stop" and experiment.preset.on_console_detach is None
    assert console_detach_policy(experiment.preset, experiment.rig) == "safe_stop"
    assert console_detach_policy(None, experiment.rig) == "safe_stop"  # no run: the rig's


@pytest.mark.parametrize(("rig", "preset", "policy"), [
    ("continue", None, "continue"),
    ("continue", "safe_stop", "safe_stop"),
    ("safe_stop", "continue", "continue"),
])
def test_the_presets_word_wins_over_the_rigs(rig: str, preset: str | None, policy: str) -> None:
    experiment = read_experiment("velocity-pi", overrides=[f"on_console_detach={preset}"] if preset else [])
    rig_obj = experiment.rig.model_copy(update={"on_console_detach": rig})
    assert console_detach_policy(experiment.preset, rig_obj) == policy


def test_an_unknown_policy_is_refused_naming_the_field() -> None:
    with pytest.raises(ConfigError) as info:
        read_experiment("velocity-pi", overrides=["on_console_detach=carry_on"])
    problems = "\n".join(info.value.problems)
    assert "on_console_detach" in problems and "safe_stop" in problems and "continue" in problems, problems
