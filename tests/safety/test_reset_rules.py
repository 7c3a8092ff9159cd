"""Reset rules (DESIGN 7): a latched trip is reset only by an explicit command, at
standstill, with the cause gone; the next start re-enables from zero torque with the
integrators and references initialised from the measured state, so nothing jumps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from runtime.errors import CommandRefused
from runtime.safety.supervisor import IDLE, TRIPPED
from safety_bench import Bench, experiment


def tripped_bench(tmp_path: Path, preset: str = "velocity-pi", at_s: float = 1.0) -> Bench:
    bench = Bench(experiment(tmp_path, preset))
    bench.start()
    bench.step(round(at_s / bench.exp.rig.period_s))
    bench.command("estop", "test")
    return bench


def test_reset_refused_while_braking(tmp_path: Path) -> None:
    bench = tripped_bench(tmp_path)
    try:
        bench.step(2)
        assert bench.supervisor.torque_on  # still braking from 10 rad/s
        with pytest.raises(CommandRefused, match="still braking"):
            bench.command("reset")
        assert bench.supervisor.state == TRIPPED
    finally:
        bench.close()


def test_reset_refused_while_moving_after_torque_off(tmp_path: Path) -> None:
    bench = tripped_bench(tmp_path)
    try:
        bench.step(1)
        bench.command("abort")  # torque off at once: the bench coasts from 10 rad/s
        bench.step(20)
        assert abs(bench.loop.sensors.motor_velocity_rad_s) > 1.0
        with pytest.raises(CommandRefused, match="not at standstill"):
            bench.command("reset")
        bench.step(4000)  # coasted to rest on friction
        bench.command("reset")
        assert bench.supervisor.state == IDLE
    finally:
        bench.close()


def test_reset_refused_while_the_cause_remains_then_accepted(tmp_path: Path) -> None:
    bench = Bench(experiment(tmp_path, "velocity-pi"))
    try:
        bench.inject("drive_fault", "load", 0x2310, 1.0)
        bench.start()
        bench.run_until_ended(5.0)
        assert bench.supervisor.first_trip.interlock == "drive_fault_load"
        assert not bench.supervisor.torque_on
        with pytest.raises(CommandRefused, match="load drive still reports 0x2310 overcurrent"):
            bench.command("reset")
        bench.command("clear_faults")  # the drive's fault is gone (a fault reset on the drive)
        bench.step(2)
        bench.command("reset")
        assert bench.supervisor.state == IDLE and bench.supervisor.first_trip is None
        bench.drain()
        assert [e.kind for e in bench.events][-1] == "reset"
    finally:
        bench.close()


def test_reset_refused_while_the_console_is_still_silent(tmp_path: Path) -> None:
    import time

    bench = Bench(experiment(tmp_path, "velocity-pi"))
    try:
        bench.start()
        bench.step(100)
        bench.control["heartbeat_required"] = 1.0
        bench.control["heartbeat_s"] = time.monotonic() - 5.0
        bench.run_until_ended(5.0)
        assert bench.supervisor.first_trip.interlock == "console_heartbeat"
        with pytest.raises(CommandRefused, match="heartbeat still missing"):
            bench.command("reset")
        bench.control["heartbeat_s"] = time.monotonic() + 3600.0  # a console is back
        bench.command("reset")
        assert bench.supervisor.state == IDLE
    finally:
        bench.close()


@pytest.mark.parametrize("preset", ["velocity-pi", "position-cascade"])
def test_re_enable_starts_from_zero_torque_without_a_jump(tmp_path: Path, preset: str) -> None:
    bench = tripped_bench(tmp_path, preset, at_s=0.6)  # mid-move for the cascade
    try:
        bench.run_until_ended(5.0)
        bench.step(500)
        bench.command("reset")
        first_rows = sum(len(r) for r in bench.rows)
        resting_at = bench.loop.sensors.motor_position_rad
        bench.start()
        bench.step(20)  # the references of both presets start after 0.1 s
        rows = np.concatenate(bench.rows)[first_rows:]
        sig = {name: rows[:, i] for i, name in enumerate(bench.signals())}
        assert sig["cycle"][0] == 0.0  # a new run
        assert np.all(np.abs(sig["motor.torque_cmd_nm"]) < 0.005)  # no torque jump at re-enable
        assert abs(sig["controller.i_nm"][0]) < 1e-4  # integrator re-initialised: one sample of a tiny error
        if preset == "position-cascade":  # the position reference starts where the motor stands
            assert abs(resting_at) > 0.1
            assert np.all(np.abs(sig["error.position_rad"]) < 1e-3)
    finally:
        bench.close()


def test_reset_is_an_explicit_command_only(tmp_path: Path) -> None:
    bench = tripped_bench(tmp_path)
    try:
        bench.run_until_ended(5.0)
        bench.step(3000)  # standing still, cause gone: still latched until told
        assert bench.supervisor.state == TRIPPED
        with pytest.raises(CommandRefused, match="reset first"):
            bench.start()
    finally:
        bench.close()
