"""Every row of the interlock table (DESIGN 7), one table-driven test each way.

Below the threshold nothing happens; beyond it the trip fires within its detection
time, the bench reaches standstill (or torque off when braking cannot help), the
torque is zero afterwards, the trip is latched (a new start is refused) and recorded
(a `trip` event naming the interlock, with value, threshold, time and cycle).

Each case runs the real loop on the real simulator (`safety_bench.Bench`), with the
stimulus a preset override, a rig setting or an injected fault.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from runtime.errors import CommandRefused
from runtime.safety.supervisor import RUNNING
from safety_bench import Bench, experiment


@dataclass(frozen=True)
class Case:
    """One interlock, one stimulus either side of its threshold."""

    trip: str  # the interlock expected to fire first
    preset: str
    onset_s: float  # when the stimulus beyond the threshold begins (run time)
    detect_s: float  # the interlock's detection time after the onset
    rig: dict[str, Any] = field(default_factory=dict)
    below_rig: dict[str, Any] = field(default_factory=dict)  # rig changes of the case below
    above_rig: dict[str, Any] = field(default_factory=dict)
    below_sets: tuple[str, ...] = ()
    above_sets: tuple[str, ...] = ()
    below: Callable[[Bench], None] | None = None  # called after start
    above: Callable[[Bench], None] | None = None
    gap_below_s: float | None = None  # wall-clock gap of every cycle from the onset
    gap_above_s: float | None = None
    gaps: int = 60  # how many late cycles
    torque_off_only: bool = False  # braking cannot stop it: torque off is the reaction


def inject(*faults: tuple) -> Callable[[Bench], None]:
    def apply(bench: Bench) -> None:
        for fault in faults:
            bench.inject(*fault)
    return apply


def heartbeat_old(bench: Bench) -> None:
    bench.control["heartbeat_required"] = 1.0
    bench.control["heartbeat_s"] = time.monotonic() - 5.0  # the console went silent 5 s ago


def heartbeat_fresh(bench: Bench) -> None:
    bench.control["heartbeat_required"] = 1.0
    bench.control["heartbeat_s"] = time.monotonic() + 3600.0  # a console that keeps beating


NO_FOLLOWING = {"limits.following_error_min_rad": 1000.0, "limits.following_error_max_rad": 1000.0}

CASES = {
    "torque_saturation": Case(
        "torque_saturation", "velocity-pi", onset_s=1.5, detect_s=0.5 + 0.002, rig=NO_FOLLOWING,
        below_sets=("load_torque.value=0.3",), above_sets=("load_torque.value=0.7",)),
    "overspeed": Case(
        "overspeed_motor|overspeed_load", "velocity-pi", onset_s=0.1, detect_s=0.3, rig={"limits.overspeed_rad_s": 20.0},
        below_sets=("reference.value=15.0",), above_sets=("reference.value=25.0",)),
    "shaft_twist": Case(
        "shaft_twist", "velocity-pi", onset_s=0.1, detect_s=0.05,  # the velocity step twists the shaft
        below_rig={"limits.twist_limit_rad": 0.05}, above_rig={"limits.twist_limit_rad": 0.01},
        below_sets=("load_torque.value=0.3",), above_sets=("load_torque.value=0.3",)),
    "position_soft_limit": Case(
        "position_soft_limit_motor|position_soft_limit_load", "position-cascade", onset_s=0.1, detect_s=0.6,
        below_rig={"limits.position_max_rad": 7.0}, above_rig={"limits.position_max_rad": 4.0}),
    "following_error": Case(
        "following_error", "position-cascade", onset_s=0.1, detect_s=0.1,
        above_rig={"limits.following_error_min_rad": 0.001, "limits.following_error_max_rad": 0.002}),
    "encoder_plausibility": Case(
        "encoder_jump_motor", "velocity-pi", onset_s=1.0, detect_s=0.002,
        below=inject(("encoder_jump", "motor", 0.5, 1.0), ("encoder_jump", "load", 0.5, 1.0)),
        above=inject(("encoder_jump", "motor", 1.0, 1.0), ("encoder_jump", "load", 1.0, 1.0))),
    "loop_overrun": Case(
        "loop_overrun", "velocity-pi", onset_s=1.0, detect_s=0.010 * 1.6 + 0.001,
        rig={"limits.overrun_trip_count": 10}, gap_below_s=0.0014, gap_above_s=0.0016),
    "loop_stall": Case(
        "loop_stall", "velocity-pi", onset_s=1.0, detect_s=0.001, rig={"limits.stall_trip_s": 0.05},
        gap_below_s=0.04, gap_above_s=0.06, gaps=1),
    "bus_frame_loss": Case(
        "bus_frame_loss", "velocity-pi", onset_s=1.0, detect_s=0.004,
        below=inject(("bus_loss", "motor", None, 1.0, 0.002)), above=inject(("bus_loss", "motor", None, 1.0)),
        torque_off_only=True),  # no frame reaches the drives: nothing to brake with
    "drive_fault": Case(
        "drive_fault_load", "velocity-pi", onset_s=1.0, detect_s=0.002,
        above=inject(("drive_fault", "load", 0x4310, 1.0))),
    "console_heartbeat": Case(
        "console_heartbeat", "velocity-pi", onset_s=0.0, detect_s=0.002, below=heartbeat_fresh, above=heartbeat_old),
    "estop": Case(
        "estop", "velocity-pi", onset_s=0.0, detect_s=0.002, above=lambda bench: bench.command("estop", "test")),
    "oscillation_twist": Case(  # a frozen motor encoder under the cascade: the shaft mode grows
        "oscillation_twist", "position-cascade", onset_s=1.0, detect_s=0.5,
        above=inject(("encoder_freeze", "motor", None, 1.0))),
    "oscillation_chatter": Case(
        "oscillation_chatter", "velocity-pi", onset_s=1.0, detect_s=0.2,
        below=inject(("unstable_gains", "motor", 0.2, 1.0)), above=inject(("unstable_gains", "motor", 2.0, 1.0))),
}


def run_case(tmp_path: Path, case: Case, beyond: bool) -> Bench:
    rig = {**case.rig, **(case.above_rig if beyond else case.below_rig)}
    exp = experiment(tmp_path, case.preset, rig, case.above_sets if beyond else case.below_sets)
    bench = Bench(exp)
    bench.start()
    stimulus = case.above if beyond else case.below
    if stimulus is not None:
        stimulus(bench)
    gap = case.gap_above_s if beyond else case.gap_below_s
    if gap is not None:  # the loop runs on time until the onset, then late on every cycle
        bench.step(round(case.onset_s / exp.rig.period_s))
        for _ in range(case.gaps):
            if not bench.loop.recording:
                break
            bench.step(1, gap_s=gap)
    bench.run_until_ended(exp.preset.duration_s + 3.0)
    return bench


@pytest.mark.parametrize("name", sorted(CASES))
def test_below_threshold_nothing_happens(tmp_path: Path, name: str) -> None:
    bench = run_case(tmp_path, CASES[name], beyond=False)
    try:
        assert bench.supervisor.first_trip is None, bench.supervisor.first_trip.describe()
        assert bench.trip_events() == []
        sig = bench.signals()
        assert sig["time_s"][-1] >= bench.exp.preset.duration_s - 0.01  # the run went to its end
    finally:
        bench.close()


@pytest.mark.parametrize("name", sorted(CASES))
def test_beyond_threshold_trips_stops_latches_and_records(tmp_path: Path, name: str) -> None:
    case = CASES[name]
    bench = run_case(tmp_path, case, beyond=True)
    try:
        sup, sig = bench.supervisor, bench.signals()
        trip = sup.first_trip
        assert trip is not None and trip.interlock in case.trip.split("|"), trip
        assert case.onset_s <= trip.time_s + 1e-9 <= case.onset_s + case.detect_s + 1e-9, trip.describe()
        # standstill reached, then torque off: the last rows write zero on both axes
        standstill = bench.exp.rig.limits.standstill_rad_s
        if not case.torque_off_only:
            assert abs(sig["motor.velocity_rad_s"][-1]) < standstill
            assert abs(sig["load.velocity_rad_s"][-1]) < standstill
        assert not sup.torque_on
        assert sig["motor.torque_cmd_nm"][-1] == 0.0 and sig["load.torque_cmd_nm"][-1] == 0.0
        assert sig["safety.state"][-1] == 3.0
        # latched: a new start is refused until a reset
        with pytest.raises(CommandRefused, match="reset first"):
            bench.start()
        # recorded: the trip event with its first fault
        events = bench.trip_events()
        assert len(events) == 1 and events[0].data["interlock"] == trip.interlock
        assert events[0].data["cycle"] == trip.cycle and events[0].data["threshold"] == trip.threshold
        # no runaway: nothing beyond the overspeed limit after the trip
        after = sig["cycle"] >= trip.cycle
        limit = bench.supervisor.limits.overspeed_rad_s
        if not case.trip.startswith("overspeed"):
            assert np.all(np.abs(sig["motor.velocity_rad_s"][after]) <= limit)
    finally:
        bench.close()


def test_torque_clamped_at_rig_limit_while_running(tmp_path: Path) -> None:
    bench = Bench(experiment(tmp_path, "velocity-pi", NO_FOLLOWING, ("load_torque.value=0.7",)))
    try:
        bench.start()
        bench.step(1800)
        sig = bench.signals()
        limit = bench.exp.rig.limits.torque_limit_nm
        assert np.max(np.abs(sig["load.torque_cmd_nm"])) == limit  # 0.7 asked, 0.5 written
        assert np.max(np.abs(sig["disturbance.torque_nm"])) == 0.7
        assert bench.supervisor.state == RUNNING  # clamped, not (yet) tripped
    finally:
        bench.close()


def test_soft_limits_refuse_enable_outside(tmp_path: Path) -> None:
    bench = Bench(experiment(tmp_path, "velocity-pi", {"limits.position_min_rad": 1.0,
                                                       "limits.position_max_rad": 5.0}))
    try:
        with pytest.raises(CommandRefused, match="outside the soft limits"):
            bench.start()
        assert bench.supervisor.state == 0 and not bench.supervisor.torque_on
    finally:
        bench.close()


def test_drive_fault_leaves_the_faulted_axis_off_and_names_the_code(tmp_path: Path) -> None:
    bench = run_case(tmp_path, CASES["drive_fault"], beyond=True)
    try:
        sig = bench.signals()
        after = sig["cycle"] > bench.supervisor.first_trip.cycle
        assert np.all(sig["load.torque_cmd_nm"][after] == 0.0)  # the faulted load drive gets nothing
        assert np.any(sig["motor.torque_cmd_nm"][after] != 0.0)  # the motor side brakes
        assert "0x4310 excess temperature (drive)" in bench.trip_events()[0].text
    finally:
        bench.close()


def test_console_loss_policy_continue_needs_the_preset_to_allow_it(tmp_path: Path) -> None:
    exp = experiment(tmp_path, "velocity-pi", {"on_console_loss": "continue"}, ("allow_console_loss=true",))
    bench = Bench(exp)
    try:
        bench.start()
        heartbeat_old(bench)
        bench.run_until_ended(exp.preset.duration_s + 3.0)
        assert bench.supervisor.first_trip is None  # runs on without a console, as declared
    finally:
        bench.close()


def test_oscillation_trip_flags_the_gains(tmp_path: Path) -> None:
    bench = run_case(tmp_path, CASES["oscillation_chatter"], beyond=True)
    try:
        flagged = bench.trip_events()[0].data["gains_flagged"]
        assert flagged["kp"] == 2.0 and flagged["ki"] == 0.3
    finally:
        bench.close()


def test_oscillation_growing_twist_envelope() -> None:
    """The envelope detector on a growing twist oscillation at the shaft's resonance."""
    from runtime.config.schema import Limits
    from runtime.safety.interlocks import Interlocks
    from runtime.safety.supervisor import EffectiveLimits

    limits = EffectiveLimits.of(Limits(torque_limit_nm=0.5, overspeed_rad_s=345.0, twist_limit_rad=0.05))
    checks = Interlocks(limits, 0.001).oscillation
    t = np.arange(0, 1.0, 0.001)
    growing = 0.001 * np.exp(8.0 * t) * np.sin(263.0 * t)  # sigma = 8/s: x1.49 per 50 ms window
    found = [checks.check(x, 0.0) for x in growing]
    first = next(i for i, f in enumerate(found) if f)
    assert found[first][0] == "oscillation_twist" and first < 600
    checks.restart()
    steady = 0.02 * np.sin(263.0 * t)  # a large but steady oscillation is the twist limit's business
    assert not any(checks.check(x, 0.0) for x in steady)


def test_one_lost_frame_holds_the_previous_torques(tmp_path: Path) -> None:
    bench = Bench(experiment(tmp_path, "velocity-pi"))
    try:
        bench.inject("bus_loss", "motor", None, 1.0, 0.002)  # two frames lost at t = 1.0 s
        bench.start()
        bench.step(1100)
        sig = bench.signals()
        k = int(np.flatnonzero(sig["bus.ok"] == 0.0)[0])
        assert sig["time_s"][k] == pytest.approx(1.0) and np.all(sig["bus.ok"][k:k + 2] == 0.0)
        for name in ("motor.torque_cmd_nm", "load.torque_cmd_nm"):  # held, not recomputed from stale data
            assert sig[name][k] == sig[name][k - 1] and sig[name][k + 1] == sig[name][k - 1]
        assert sig["bus.ok"][k + 2] == 1.0 and bench.supervisor.first_trip is None
    finally:
        bench.close()


@pytest.mark.parametrize("scheduled", [True, False])
def test_a_fault_lasts_exactly_its_duration(tmp_path: Path, scheduled: bool) -> None:
    bench = Bench(experiment(tmp_path, "velocity-pi"))
    try:
        bench.start()
        bench.step(500)
        bench.inject("bus_loss", "motor", None, 1.0 if scheduled else None, 0.002)
        bench.step(600)
        assert int(np.sum(bench.signals()["bus.ok"] == 0.0)) == 2
    finally:
        bench.close()
