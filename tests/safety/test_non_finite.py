"""Non-finite values trip (issue 18): a NaN or an infinity in a measurement cuts the torque
at once (`non_finite_sensor`: there is nothing to brake on); one in a torque request of
the chain safe-stops on the (finite) measurements (`non_finite_command`)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from runtime.config.schema import Limits
from runtime.safety.supervisor import STOPPING, TRIPPED, EffectiveLimits, Supervisor
from safety_bench import Bench, experiment

DT = 0.001
LIMITS = Limits(torque_limit_nm=0.5, overspeed_rad_s=300.0, twist_limit_rad=0.05,
                standstill_rad_s=1.0, safe_stop_decel_rad_s2=300.0, safe_stop_timeout_s=2.0,
                torque_saturation_trip_s=0.5)
BAD = [math.nan, math.inf, -math.inf]


def running() -> Supervisor:
    sup = Supervisor(EffectiveLimits.of(LIMITS), DT)
    assert sup.arm() is None
    return sup


@pytest.mark.parametrize("bad", BAD)
@pytest.mark.parametrize("where", ["motor_velocity", "load_velocity", "twist", "all"])
def test_a_non_finite_measurement_trips_and_cuts_the_torque(where: str, bad: float) -> None:
    sup = running()
    values = {"motor_velocity": 1.0, "load_velocity": 1.0, "twist": 0.001}
    for name in values:
        if where in (name, "all"):
            values[name] = bad
    for k in range(3):  # three cycles in a row: never a NaN torque, latched from the first
        torques = sup.apply(k, k * DT, values["motor_velocity"], values["load_velocity"], values["twist"],
                            math.nan if where == "all" else 0.1, 0.0)
        assert torques == (0.0, 0.0)
        assert sup.state == TRIPPED and not sup.torque_on
        assert sup.first_trip.interlock == "non_finite_sensor" and sup.first_trip.cycle == 0


@pytest.mark.parametrize("bad", BAD)
@pytest.mark.parametrize("axis", [0, 1])
def test_a_non_finite_command_trips_and_brakes_on_the_measurements(axis: int, bad: float) -> None:
    sup = running()
    request = [0.1, 0.0]
    request[axis] = bad
    tau_m, tau_l = sup.apply(0, 0.0, 50.0, 50.0, 0.0, *request)
    assert sup.state == TRIPPED and sup.first_trip.interlock == "non_finite_command"
    assert sup.torque_on and math.isfinite(tau_m) and math.isfinite(tau_l)
    assert tau_m < 0.0 and tau_l < 0.0  # braking against the motion
    for k in range(1, 4):
        assert all(math.isfinite(x) for x in sup.apply(k, k * DT, 50.0, 50.0, 0.0, 0.0, 0.0))


def test_a_non_finite_measurement_while_braking_cuts_the_torque() -> None:
    sup = running()
    sup.request_stop(50.0, 50.0)
    assert sup.state == STOPPING
    assert sup.apply(0, 0.0, math.nan, 50.0, 0.0, 0.0, 0.0) == (0.0, 0.0)
    assert sup.state == TRIPPED and not sup.torque_on and sup.first_trip.interlock == "non_finite_sensor"


@pytest.mark.parametrize("attribute", ["motor_velocity_rad_s", "load_position_rad", "motor_torque_nm"])
def test_the_loop_trips_on_a_nan_from_the_plant_and_ends_the_run(tmp_path: Path, attribute: str) -> None:
    """The whole cycle: a NaN the simulator reports (speed, position, torque actual) trips
    `non_finite_sensor`, is recorded, and the run ends with zero torque written, with no
    NaN reaching the backend (whose write would raise: an internal fault)."""
    bench = Bench(experiment(tmp_path, "velocity-pi"))
    try:
        bench.start()
        bench.step(300)
        setattr(bench.backend.inner.plant, attribute, math.nan)
        bench.run_until_ended(3.0)  # a NaN speed never reads as rest: the coasting limit (2 s) ends it
        assert bench.tripped() and not bench.supervisor.torque_on
        assert bench.supervisor.first_trip.interlock == "non_finite_sensor"
        assert [e.data["interlock"] for e in bench.trip_events()] == ["non_finite_sensor"]
        commands = bench.signals()["motor.torque_cmd_nm"]
        assert commands[300:].tolist() == [0.0] * len(commands[300:])
        assert not bench.loop.recording
    finally:
        bench.close()
