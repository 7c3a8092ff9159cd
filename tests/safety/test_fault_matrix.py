"""The fault matrix: every `--inject` kind on velocity-pi and position-cascade, on
sim-paper and sim-paper-real, as fast as possible and at wall-clock pace.

Each case runs the real runtime (a spawned loop process on the simulator;
`fault_matrix_cases.py`) and checks: the interlock that tripped first, its detection
time after the fault, no runaway, and the end of the recording: torque off on both
axes, and both axes at rest by the simulator's own plant state, or (a lost bus, whose
repeated readings can never show rest) torque off after the coasting time limit. The
table of docs/safety.md is this matrix, printed by benchmarks/fault_matrix.py.

As fast as possible the wall-clock checks (loop stall, console heartbeat) are off, so
those two faults ride through; at wall-clock pace they trip.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from fault_matrix_cases import Case, Outcome, cases, run_case

from runtime.backends.faults import parse_fault
from runtime.presets import load_preset
from runtime.loop_host import Runtime

SENSOR_TRIPS = {"shaft_twist", "following_error", "oscillation_twist", "oscillation_chatter", "torque_saturation"}
# the interlocks allowed to fire first, per kind; None: no trip, the run ends normally
FIRST_TRIP: dict[str, Any] = {
    "encoder_freeze": SENSOR_TRIPS,
    "encoder_jump": {"encoder_jump_motor"},
    "encoder_sign_flip": SENSOR_TRIPS | {"overspeed_motor"},
    "external_torque": {"following_error", "torque_saturation", "shaft_twist"},
    "added_delay": {"shaft_twist", "oscillation_twist", "oscillation_chatter"},
    "loop_stall": {"wall": {"loop_stall"}, "afap": None},
    "drive_fault": {"drive_fault_motor"},
    "bus_loss": {"bus_frame_loss"},
    "unstable_gains": {"oscillation_chatter", "oscillation_twist"},
    "heartbeat_loss": {"wall": {"console_heartbeat"}, "afap": None},
}
# the longest detection after the fault, run time [s]: one cycle for what a reading shows
# at once, the bus' 3 misses in a row, the heartbeat timeout (0.5 s) plus the 20 ms the
# injection time is known to, the rest within the oscillation windows and the twist build-up
DETECTION_MAX_S = {"encoder_jump": 0.0015, "drive_fault": 0.0015, "bus_loss": 0.0035,
                   "loop_stall": 0.0015, "heartbeat_loss": 0.6}
DETECTION_MAX_OTHERWISE_S = 0.3
# how the recording ends: at rest, except where the readings cannot show it
ENDED_BY = {"bus_loss": "coast timeout"}


def check(o: Outcome) -> None:
    c = o.case
    expected = FIRST_TRIP[c.kind]
    if isinstance(expected, dict):
        expected = expected["afap" if c.as_fast_as_possible else "wall"]
    if expected is None:
        assert o.interlock is None, o.info["trips"]
    else:
        assert o.interlock in expected, o.info["trips"]
        assert 0.0 <= o.detection_s <= DETECTION_MAX_S.get(c.kind, DETECTION_MAX_OTHERWISE_S), o.detection_s
    # no runaway: once tripped (or, untripped, once the fault began) nothing much faster than before
    assert o.peak_after_trip_rad_s <= 1.5 * o.peak_before_trip_rad_s + 10.0, (o.peak_after_trip_rad_s,
                                                                             o.peak_before_trip_rad_s)
    # the end of the recording: torque off, and the bench at rest (the plant's own speeds)
    assert o.torque_off, (o.last_torque_nm, o.info["end"])
    assert o.last_state == (0 if o.interlock is None else 3)
    assert o.ended_by == ENDED_BY.get(c.kind, "at rest"), o.info["end"]
    if o.ended_by == "coast timeout":
        assert o.coast_s == pytest.approx(o.timeout_s)
    assert o.at_rest, f"{c.id}: plant at {o.true_end_rad_s:.2f} rad/s when the recording ended ({o.info['end']})"


@pytest.mark.parametrize("case", cases(as_fast_as_possible=True), ids=lambda c: c.id)
def test_fault_as_fast_as_possible_trips_and_ends_at_rest(case: Case) -> None:
    check(run_case(case))


@pytest.mark.slow
@pytest.mark.rt
@pytest.mark.parametrize("case", cases(as_fast_as_possible=False), ids=lambda c: c.id)
def test_fault_at_wall_clock_pace_trips_and_ends_at_rest(case: Case) -> None:
    check(run_case(case))


# -- variants of the faults on velocity-pi and position-cascade, sim-paper, as fast as possible

# (fault as for --inject, interlocks allowed to fire first, or None for no trip)
VARIANTS = [
    ("encoder_freeze:axis=load,at_s=1.0", SENSOR_TRIPS),
    ("encoder_jump:axis=load,value=-1.0,at_s=1.0", {"encoder_jump_load"}),
    ("encoder_sign_flip:axis=load,at_s=1.0", SENSOR_TRIPS),
    ("external_torque:axis=motor,value=0.05,at_s=1.0,duration_s=1.0", None),  # the loop rejects it
    ("added_delay:value=0.002,at_s=1.0", {"velocity-pi": None,  # the slow PI loop tolerates 2 ms more
                                          "position-cascade": {"shaft_twist", "oscillation_twist",
                                                               "oscillation_chatter"}}),
    ("drive_fault:axis=load,value=0x7121,at_s=1.0", {"drive_fault_load"}),
    ("bus_loss:at_s=1.0,duration_s=0.002", None),  # two frames lost: held, no trip
]


def run_with_fault(preset: str, fault: str) -> tuple[dict, dict[str, np.ndarray]]:
    exp = load_preset(preset)
    runtime = Runtime(exp.rig, as_fast_as_possible=True, seed=exp.preset.seed)  # exit_when_idle: see _run_served
    runtime.start()
    try:
        spec = parse_fault(fault)  # scheduled before the start: the same cycle every time
        runtime.inject(spec.kind, spec.axis, spec.value, spec.at_s, spec.duration_s)
        run = runtime.start_run(exp)
        runtime.wait_run(timeout_s=120)
    finally:
        runtime.close()
    return run.info, run.signals()


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["velocity-pi", "position-cascade"])
@pytest.mark.parametrize("fault, expected", VARIANTS, ids=[v[0].split(":")[0] + "-" + str(i) for i, v in enumerate(VARIANTS)])
def test_fault_variant_has_its_outcome_and_ends_at_rest(preset: str, fault: str, expected: Any) -> None:
    if isinstance(expected, dict):  # the outcome depends on the experiment
        expected = expected[preset]
    info, sig = run_with_fault(preset, fault)
    trips = info.get("trips", [])
    if expected is None:
        assert not info["tripped"], trips
    else:
        assert info["tripped"] and trips and trips[0]["interlock"] in expected, trips
        assert trips[0]["time_s"] >= 1.0 - 1e-9  # not before the fault began
    speed = np.maximum(np.abs(sig["motor.velocity_rad_s"]), np.abs(sig["load.velocity_rad_s"]))
    before = speed[sig["time_s"] < 1.0]
    assert speed[sig["time_s"] >= 1.0].max() <= 1.5 * before.max() + 10.0
    assert sig["motor.torque_cmd_nm"][-1] == 0.0 and sig["load.torque_cmd_nm"][-1] == 0.0
    end = info["end"]
    assert end["by"] == "at rest" and not end["torque_on"], end
    assert max(abs(v) for v in end["plant"].values()) < load_preset(preset).rig.limits.standstill_rad_s, end


@pytest.mark.slow
def test_sustained_external_torque_beyond_the_brake_ends_in_torque_off_at_the_time_limit() -> None:
    """0.8 N*m on the load for good: both drives (1 N*m) brake against it, but a P brake
    holds it only at a speed, so the safe stop ends at its time limit in torque off and
    the bench coasts on, pushed (docs/safety.md: not guaranteed)."""
    info, sig = run_with_fault("velocity-pi", "external_torque:axis=load,value=0.8,at_s=1.0")
    names = [t["interlock"] for t in info["trips"]]
    assert names[0] == "following_error" and "safe_stop_overpowered" in names and "safe_stop_ramp" not in names
    limits = load_preset("velocity-pi").rig.limits
    end = info["end"]
    assert end["by"] == "coast timeout" and end["coast_s"] == pytest.approx(limits.safe_stop_timeout_s)
    assert not end["torque_on"] and sig["motor.torque_cmd_nm"][-1] == 0.0 and sig["load.torque_cmd_nm"][-1] == 0.0
    braking = (sig["safety.state"] == 3) & (sig["motor.torque_cmd_nm"] != 0.0)
    speed = np.maximum(np.abs(sig["motor.velocity_rad_s"]), np.abs(sig["load.velocity_rad_s"]))
    assert braking.sum() * 0.001 == pytest.approx(limits.safe_stop_timeout_s, abs=0.01)  # braked to the limit
    assert speed[braking].max() < 60.0  # held while braking; the runaway starts at torque off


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
