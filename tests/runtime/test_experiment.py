"""Live tuning through the experiment chain reaches the block it names."""

from __future__ import annotations

import pytest

from runtime.errors import CommandRefused
from runtime.experiment import ExperimentChain
from runtime.presets import load_preset


@pytest.mark.parametrize(
    ("path", "attribute"),
    [
        ("controller.position.kp", "position_kp"),
        ("controller.position.velocity_feedforward", "velocity_feedforward"),
        ("controller.position.accel_feedforward", "accel_feedforward"),
    ],
)
def test_position_parameters_are_tunable_live(path: str, attribute: str) -> None:
    chain = ExperimentChain(load_preset("position-cascade"))
    before = getattr(chain.controller, attribute)
    chain.set_param(path, before * 0.5 + 0.125)
    assert getattr(chain.controller, attribute) == pytest.approx(before * 0.5 + 0.125)


def test_velocity_gain_reaches_the_pid() -> None:
    chain = ExperimentChain(load_preset("velocity-pi"))
    chain.set_param("controller.velocity.kp", 0.123)
    assert chain.velocity_law.kp == pytest.approx(0.123)


def test_position_parameter_of_a_velocity_experiment_is_refused() -> None:
    chain = ExperimentChain(load_preset("velocity-pi"))
    with pytest.raises(CommandRefused, match="no position loop"):
        chain.set_param("controller.position.kp", 10.0)


def test_untunable_path_is_refused() -> None:
    chain = ExperimentChain(load_preset("velocity-pi"))
    with pytest.raises(CommandRefused, match="cannot be tuned live"):
        chain.set_param("controller.velocity.output_limit_nm", 1.0)
