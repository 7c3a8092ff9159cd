"""Runtime.call and start_run against a real loop process: replies are matched to their
command, and a start's designs are done in the server, before the loop is asked."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from runtime.config.load import load_rig
from runtime.errors import CommandRefused, MotionbenchError
from runtime.presets import load_preset
from runtime.loop_host import Runtime


@pytest.fixture
def runtime() -> Iterator[Runtime]:
    rig, _, _ = load_rig("sim-paper")
    rt = Runtime(rig, realtime=False)
    rt.start()
    yield rt
    rt.close()


def test_a_late_reply_is_never_taken_for_the_next_commands(runtime: Runtime) -> None:
    # no time to answer: the reply to clear_faults ({}, accepted) comes after the call gave up
    with pytest.raises(MotionbenchError, match="did not answer 'clear_faults' within 0 s"):
        runtime.call("clear_faults", timeout_s=0.0)
    # the next command gets its own reply (a refusal), not the late acceptance
    with pytest.raises(CommandRefused, match="no experiment is running"):
        runtime.call("stop")
    assert any("late reply to an abandoned command dropped" in line for line in runtime.log), runtime.log
    assert runtime.call("clear_faults") == {}


def test_a_design_that_cannot_be_built_is_refused_before_the_loop_is_asked(runtime: Runtime) -> None:
    exp = load_preset("hinf-mixed", overrides=("robust.load_torque_nm=0.2", "robust.bandwidth_rad_s=60"))
    with pytest.raises(CommandRefused, match=r"lower robust.load_torque_nm \(0.2\)"):
        runtime.start_run(exp)
    assert runtime.run is None and runtime.forwarder is None  # the refused run never existed
    assert runtime.status()["state"] == "idle"
    run = runtime.start_run(load_preset("velocity-pi", overrides=("duration_s=0.2",)))  # and the next one starts
    runtime.wait_run(timeout_s=30)
    assert not run.info["tripped"], run.info
