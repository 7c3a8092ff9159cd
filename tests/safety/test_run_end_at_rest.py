"""When a run ends after torque off: the bench at rest, or the coasting time limit
(runtime/safety/coast.py), on the real loop and simulator (`safety_bench.Bench`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from safety_bench import Bench, experiment

from runtime.backends.base import Sensors
from runtime.errors import CommandRefused
from runtime.safety.coast import AT_REST, COAST_TIMEOUT, Coast


def sensors(w_m: float, w_l: float, bus_ok: bool = True) -> Sensors:
    s = Sensors()
    s.motor_velocity_rad_s, s.load_velocity_rad_s, s.bus_ok = w_m, w_l, bus_ok
    return s


def test_coast_ends_after_a_dwell_at_rest_or_at_the_time_limit() -> None:
    coast = Coast(standstill_rad_s=1.0, dt_s=0.001, timeout_s=0.5)
    coast.begin(already_at_rest=False)
    assert [coast.over(sensors(0.5, 0.5)) for _ in range(100)][-2:] == [None, AT_REST]  # 0.1 s still
    coast.begin(already_at_rest=False)
    ends = [coast.over(sensors(0.5, 0.5, bus_ok=False)) for _ in range(500)]  # stale readings: never rest
    assert ends[-2:] == [None, COAST_TIMEOUT] and coast.coast_s == pytest.approx(0.5)
    coast.begin(already_at_rest=True)  # the safe stop dwelled at standstill already
    assert coast.over(sensors(0.2, 0.1)) == AT_REST
    coast.begin(already_at_rest=True)
    assert coast.over(sensors(5.0, 0.1)) is None  # moving again: count afresh


def coasting_bench(tmp_path: Path) -> Bench:
    """velocity-pi at 10 rad/s, a lost bus at 1 s: torque off at once, the bench coasts."""
    bench = Bench(experiment(tmp_path, "velocity-pi"))
    bench.inject("bus_loss", at_s=1.0)
    bench.start()
    for _ in range(11):
        bench.step(100)
    assert bench.tripped() and not bench.supervisor.torque_on
    return bench


def limits_of(bench: Bench) -> float:
    return bench.exp.rig.limits.standstill_rad_s * 0.9  # below the threshold, on the plant's own speed


def test_a_run_records_while_the_bench_coasts_after_torque_off(tmp_path: Path) -> None:
    bench = coasting_bench(tmp_path)
    try:
        assert bench.loop.recording  # before: the recording ended the cycle torque went off
        with pytest.raises(CommandRefused, match=r"tripped \(bus_frame_loss.*reset first"):
            bench.command("start", bench.exp)  # the latch is said first: it is what holds the bench
        with pytest.raises(CommandRefused, match="not at standstill"):
            bench.command("reset")
        bench.command("clear_faults")  # the frames arrive again: fresh readings show the bench slow down
        plant = bench.backend.inner.plant
        for _ in range(5000):  # the first cycle below standstill: reset, while the rest dwell runs
            bench.step(1)
            if max(abs(plant.motor_velocity_rad_s), abs(plant.load_velocity_rad_s)) < limits_of(bench):
                break
        bench.command("reset")
        assert bench.loop.recording and not bench.tripped()
        with pytest.raises(CommandRefused, match="still recording while the bench coasts"):
            bench.command("start", bench.exp)
        bench.run_until_ended(max_s=5.0)
        sig = bench.signals()
        limits = bench.exp.rig.limits
        ended = next(m[1] for m in iter(bench.conn.recv, None) if m[0] == "ended")
        assert ended["end"]["by"] == "at rest" and not ended["end"]["torque_on"]
        plant = bench.backend.inner.plant
        assert max(abs(plant.motor_velocity_rad_s), abs(plant.load_velocity_rad_s)) < limits.standstill_rad_s
        moving = np.abs(sig["motor.velocity_rad_s"]) > limits.standstill_rad_s
        assert moving[sig["time_s"] > 1.1].any()  # the coast is in the recording
        assert np.all(sig["motor.torque_cmd_nm"][sig["time_s"] > 1.01] == 0.0)
        bench.start()  # at rest and ended: a new run may start
    finally:
        bench.close()
