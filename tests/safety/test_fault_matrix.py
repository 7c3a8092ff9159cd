"""The fault-injection matrix: each fault against the presets of the runtime core.

Every case runs the real runtime (a spawned loop process on the simulator, as fast as
possible, so the outcome does not depend on this machine's load) and injects the fault
through `Runtime.inject`, the path the IPC `inject` command and `--inject` take. The
expected outcome is the set of interlocks allowed to fire first (None: the bench rides
it out and the run ends normally); in every case there is no runaway: no axis beyond
the overspeed limit, nothing much faster than the experiment itself went before the
fault, and torque off at the end.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from runtime.backends.faults import parse_fault
from runtime.presets import load_preset
from runtime.server import Runtime

pytestmark = pytest.mark.slow

SENSOR_TRIPS = {"shaft_twist", "following_error", "oscillation_twist", "oscillation_chatter", "torque_saturation"}
# (fault as for --inject, interlocks allowed to fire first, or None for no trip)
MATRIX = [
    ("encoder_freeze:axis=motor,at_s=1.0", SENSOR_TRIPS),
    ("encoder_freeze:axis=load,at_s=1.0", SENSOR_TRIPS),
    ("encoder_jump:axis=motor,value=1.0,at_s=1.0", {"encoder_jump_motor"}),
    ("encoder_jump:axis=load,value=-1.0,at_s=1.0", {"encoder_jump_load"}),
    ("encoder_sign_flip:axis=motor,at_s=1.0", SENSOR_TRIPS | {"overspeed_motor"}),
    ("encoder_sign_flip:axis=load,at_s=1.0", SENSOR_TRIPS),
    # beyond the drives' 0.5 N*m: the loop loses the load (0.4 N*m it rejects, as it should)
    ("external_torque:axis=load,value=0.8,at_s=1.0", {"following_error", "torque_saturation"}),
    ("external_torque:axis=motor,value=0.05,at_s=1.0,duration_s=1.0", None),
    ("added_delay:value=0.005,at_s=1.0", {"shaft_twist", "oscillation_twist", "oscillation_chatter"}),
    ("added_delay:value=0.002,at_s=1.0", {"velocity-pi": None,  # the slow PI loop tolerates 2 ms more
                                          "position-cascade": {"shaft_twist", "oscillation_twist",
                                                               "oscillation_chatter"}}),
    ("drive_fault:axis=motor,value=0x2310,at_s=1.0", {"drive_fault_motor"}),
    ("drive_fault:axis=load,value=0x7121,at_s=1.0", {"drive_fault_load"}),
    ("bus_loss:at_s=1.0", {"bus_frame_loss"}),
    ("bus_loss:at_s=1.0,duration_s=0.002", None),
    ("unstable_gains:value=2.0,at_s=1.0", {"oscillation_chatter", "oscillation_twist"}),
]


def run_with_fault(preset: str, fault: str) -> tuple[dict, dict[str, np.ndarray]]:
    exp = load_preset(preset)
    runtime = Runtime(exp.rig, as_fast_as_possible=True, exit_when_idle=True, seed=exp.preset.seed)
    runtime.start()
    try:
        spec = parse_fault(fault)  # scheduled before the start: the same cycle every time
        runtime.inject(spec.kind, spec.axis, spec.value, spec.at_s, spec.duration_s)
        run = runtime.start_run(exp)
        runtime.wait_run(timeout_s=120)
    finally:
        runtime.close()
    return run.info, run.signals()


@pytest.mark.parametrize("preset", ["velocity-pi", "position-cascade"])
@pytest.mark.parametrize("fault, expected", MATRIX, ids=[m[0].split(":")[0] + "-" + str(i) for i, m in enumerate(MATRIX)])
def test_injected_fault_has_its_expected_outcome_and_no_runaway(preset: str, fault: str, expected: Any) -> None:
    if isinstance(expected, dict):  # the outcome depends on the experiment
        expected = expected[preset]
    info, sig = run_with_fault(preset, fault)
    trips = info.get("trips", [])
    if expected is None:
        assert not info["tripped"], trips
    else:
        assert info["tripped"] and trips, f"{fault} on {preset} did not trip"
        assert trips[0]["interlock"] in expected, trips
        assert trips[0]["time_s"] >= 1.0 - 1e-9  # not before the fault began
    speed = np.maximum(np.abs(sig["motor.velocity_rad_s"]), np.abs(sig["load.velocity_rad_s"]))
    assert speed.max() <= 345.0  # the rig's overspeed limit
    if trips:  # no runaway: once tripped, the bench never gets much faster than it was
        tripped = sig["cycle"] >= trips[0]["cycle"]
        assert speed[tripped].max() <= 1.5 * speed[~tripped].max() + 5.0, (speed[tripped].max(), speed[~tripped].max())
    else:
        before, after = speed[sig["time_s"] < 1.0], speed[sig["time_s"] >= 1.0]
        assert after.max() <= 1.5 * before.max() + 10.0, (after.max(), before.max())
    assert sig["motor.torque_cmd_nm"][-1] == 0.0 and sig["load.torque_cmd_nm"][-1] == 0.0
    assert sig["safety.state"][-1] in (0.0, 3.0)  # idle after a normal end, or tripped


@pytest.mark.parametrize("fault, interlock", [("loop_stall:value=1.5,at_s=0.5", "loop_stall"),
                                              ("heartbeat_loss", "console_heartbeat")])
def test_wall_clock_faults_trip_the_real_time_loop(fault: str, interlock: str) -> None:
    """A real stall of the loop and a real silence of the console, at wall-clock pace."""
    exp = load_preset("velocity-pi")
    runtime = Runtime(exp.rig, exit_when_idle=True)  # SCHED_FIFO where allowed, as the bench runs
    runtime.start()
    try:
        run = runtime.start_run(exp)
        spec = parse_fault(fault)
        runtime.inject(spec.kind, spec.axis, spec.value, spec.at_s, spec.duration_s)
        runtime.wait_run(timeout_s=30)
    finally:
        runtime.close()
    trips = run.info["trips"]
    assert run.info["tripped"] and trips[0]["interlock"] == interlock, trips
    sig = run.signals()
    assert sig["motor.torque_cmd_nm"][-1] == 0.0 and sig["safety.state"][-1] == 3.0
    assert abs(sig["motor.velocity_rad_s"][-1]) < exp.rig.limits.standstill_rad_s


@pytest.mark.parametrize("bad, fragment", [
    ("no_such_fault", "unknown fault"),
    ("encoder_jump", "needs value"),
    ("encoder_jump:value=nan", "finite"),
    ("encoder_jump:value=1e9", "outside"),
    ("encoder_freeze:axis=middle", "axis must be one of"),
    ("drive_fault:value=1.5", "integer error code"),
    ("loop_stall:value=-1", "outside"),
    ("encoder_freeze:at_s=-1", "at_s must lie in"),
    ("encoder_freeze:when=1", "is not one of"),
    ("encoder_jump:value=abc", "is not a number"),
])
def test_bad_fault_specs_are_refused_with_a_reason(bad: str, fragment: str) -> None:
    from runtime.errors import CommandRefused

    with pytest.raises(CommandRefused, match=fragment):
        parse_fault(bad)
