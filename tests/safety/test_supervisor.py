"""The first safety layer: clamp, trips, latch, safe stop and reset rules."""

from __future__ import annotations

import pytest

from runtime.config.schema import Limits
from runtime.safety.supervisor import IDLE, RUNNING, STOPPING, TRIPPED, EffectiveLimits, Supervisor

DT = 0.001
LIMITS = Limits(torque_limit_nm=0.5, overspeed_rad_s=300.0, twist_limit_rad=0.05,
                standstill_rad_s=1.0, safe_stop_decel_rad_s2=300.0, safe_stop_timeout_s=2.0,
                torque_saturation_trip_s=0.5)


def running() -> Supervisor:
    sup = Supervisor(EffectiveLimits.of(LIMITS), DT)
    assert sup.arm() is None
    return sup


def test_idle_writes_zero_torque() -> None:
    sup = Supervisor(EffectiveLimits.of(LIMITS), DT)
    assert sup.apply(0, 0.0, 0.0, 0.0, 0.0, 0.3, -0.3) == (0.0, 0.0)
    assert sup.state == IDLE and not sup.torque_on


@pytest.mark.parametrize("request_nm, expected_nm", [(0.3, 0.3), (0.7, 0.5), (-2.0, -0.5), (0.5, 0.5)])
def test_torque_clamped_at_rig_limit(request_nm: float, expected_nm: float) -> None:
    sup = running()
    assert sup.apply(0, 0.0, 0.0, 0.0, 0.0, request_nm, request_nm) == (expected_nm, expected_nm)
    assert sup.state == RUNNING


# (interlock, motor velocity, load velocity, twist) just beyond each threshold
TRIPS = [
    ("overspeed_motor", 300.5, 0.0, 0.0),
    ("overspeed_motor", -300.5, 0.0, 0.0),
    ("overspeed_load", 0.0, 301.0, 0.0),
    ("shaft_twist", 0.0, 0.0, 0.0501),
    ("shaft_twist", 0.0, 0.0, -0.0502),
]


@pytest.mark.parametrize("interlock, w_m, w_l, twist", TRIPS)
def test_trip_fires_beyond_threshold_and_latches(interlock: str, w_m: float, w_l: float, twist: float) -> None:
    sup = running()
    sup.apply(7, 0.007, w_m, w_l, twist, 0.1, 0.0)
    assert sup.state == TRIPPED
    assert sup.first_trip is not None and sup.first_trip.interlock == interlock
    assert sup.first_trip.cycle == 7 and sup.first_trip.value in (w_m, w_l, twist)


@pytest.mark.parametrize("interlock, w_m, w_l, twist", TRIPS)
def test_no_trip_just_below_threshold(interlock: str, w_m: float, w_l: float, twist: float) -> None:
    sup = running()
    sup.apply(0, 0.0, w_m * 0.99, w_l * 0.99, twist * 0.99, 0.1, 0.0)
    assert sup.state == RUNNING and sup.first_trip is None


def test_saturation_trips_only_after_its_time() -> None:
    sup = running()
    for k in range(500):
        sup.apply(k, k * DT, 0.0, 0.0, 0.0, 1.0, 0.0)
    assert sup.state == RUNNING
    sup.apply(500, 0.5, 0.0, 0.0, 0.0, 1.0, 0.0)
    sup.apply(501, 0.501, 0.0, 0.0, 0.0, 1.0, 0.0)
    assert sup.state == TRIPPED and sup.first_trip.interlock == "torque_saturation"


def test_saturation_timer_restarts_when_torque_leaves_the_limit() -> None:
    sup = running()
    for k in range(2000):
        sup.apply(k, k * DT, 0.0, 0.0, 0.0, 1.0 if k % 400 else 0.0, 0.0)
    assert sup.state == RUNNING


def test_safe_stop_brakes_against_motion_then_torque_off() -> None:
    sup = running()
    sup.trip("estop", 1.0, 0.0, 0.0, 0)
    tau_m, tau_l = sup.apply(0, 0.0, 100.0, 100.0, 0.0, 0.4, 0.0)
    assert sup.state == TRIPPED and sup.torque_on
    assert tau_m < 0 and tau_l < 0  # braking both axes
    # once both axes are at standstill and the ramps have reached zero: torque off
    for k in range(1, 1000):
        sup.apply(k, k * DT, 0.2, 0.1, 0.0, 0.4, 0.0)
    assert not sup.torque_on
    assert sup.apply(1000, 1.0, 0.2, 0.1, 0.0, 0.4, 0.4) == (0.0, 0.0)


def test_safe_stop_ends_after_time_limit_even_if_still_moving() -> None:
    sup = running()
    sup.trip("estop", 1.0, 0.0, 0.0, 0)
    for k in range(int(LIMITS.safe_stop_timeout_s / DT) + 2):
        sup.apply(k, k * DT, 50.0, 50.0, 0.0, 0.0, 0.0)
    assert not sup.torque_on


def test_first_fault_kept_and_consequential_apart() -> None:
    sup = running()
    sup.apply(1, 0.001, 0.0, 0.0, 0.06, 0.0, 0.0)
    sup.apply(2, 0.002, 400.0, 0.0, 0.06, 0.0, 0.0)
    assert sup.first_trip.interlock == "shaft_twist"
    # 0 -> 400 rad/s while braking: the brake-ramp monitor also cuts the torque
    assert [t.interlock for t in sup.consequential] == ["overspeed_motor", "safe_stop_ramp"]
    assert not sup.torque_on


def test_normal_stop_is_not_latched() -> None:
    sup = running()
    sup.request_stop(10.0, 10.0)
    assert sup.state == STOPPING
    for k in range(200):
        sup.apply(k, k * DT, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert sup.state == IDLE and sup.first_trip is None and sup.arm() is None


def test_start_refused_while_tripped() -> None:
    sup = running()
    sup.trip("estop", 1.0, 0.0, 0.0, 0)
    sup.apply(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert "reset first" in sup.arm()


@pytest.mark.parametrize("w_m, w_l, twist, causes, refused_because", [
    (5.0, 0.0, 0.0, [], "not at standstill"),
    (0.0, -3.0, 0.0, [], "not at standstill"),
    (0.0, 0.0, 0.07, [], "shaft twist"),
    (0.0, 0.0, 0.0, ["console heartbeat still missing"], "heartbeat"),
])
def test_reset_refused_while_moving_or_cause_present(w_m: float, w_l: float, twist: float,
                                                     causes: list[str], refused_because: str) -> None:
    sup = running()
    sup.trip("estop", 1.0, 0.0, 0.0, 0)
    for k in range(2500):
        sup.apply(k, k * DT, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert not sup.torque_on
    reason = sup.reset_refusal(w_m, w_l, twist, causes)
    assert reason is not None and refused_because in reason
    assert sup.state == TRIPPED


def test_reset_accepted_at_standstill_then_start_again() -> None:
    sup = running()
    sup.trip("estop", 1.0, 0.0, 0.0, 0)
    for k in range(2500):
        sup.apply(k, k * DT, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert sup.reset_refusal(0.0, 0.0, 0.0, []) is None
    sup.reset()
    assert sup.state == IDLE and sup.first_trip is None
    assert sup.arm() is None


def test_reset_refused_while_still_braking() -> None:
    sup = running()
    sup.trip("estop", 1.0, 0.0, 0.0, 0)
    sup.apply(0, 0.0, 50.0, 50.0, 0.0, 0.0, 0.0)
    assert "braking" in sup.reset_refusal(0.0, 0.0, 0.0, [])


def test_preset_may_only_tighten_limits() -> None:
    from runtime.config.schema import SafetySettings

    eff = EffectiveLimits.of(LIMITS, SafetySettings(overspeed_rad_s=100.0, torque_limit_nm=5.0))
    assert eff.overspeed_rad_s == 100.0
    assert eff.torque_limit_nm == 0.5  # a looser request never loosens the rig


def test_a_trip_at_rest_latches_at_once_and_needs_a_reset() -> None:
    """An E-stop pressed while idle shows as tripped now, not at the start of the next run."""
    from runtime.config.schema import Limits

    limits = EffectiveLimits.of(Limits(torque_limit_nm=0.5, overspeed_rad_s=345.0, twist_limit_rad=0.05))
    sup = Supervisor(limits, 0.001)
    sup.trip("estop", 1.0, 0.0, 0.0, 0)
    assert sup.state == TRIPPED and not sup.torque_on and sup.first_trip.interlock == "estop"
    assert sup.apply(1, 0.001, 0.0, 0.0, 0.0, 0.1, 0.0) == (0.0, 0.0)
    assert "reset first" in sup.arm()
    assert sup.reset_refusal(0.0, 0.0, 0.0, []) is None
    sup.reset()
    assert sup.state == IDLE and sup.arm() is None


def test_brake_overpowered_by_an_outside_torque_keeps_braking() -> None:
    """Both axes speed up together against the brake (encoders agree: the twist is within
    the shaft's reach): something outside the drives pushes; torque off would free the bench."""
    sup = running()
    sup.trip("following_error", 2.0, 1.0, 0.0, 0)
    sup.apply(0, 0.0, 40.0, 40.0, 0.0, 0.0, 0.0)
    tau_m, tau_l = sup.apply(1, DT, 60.0, 60.0, 0.04, 0.0, 0.0)
    assert sup.torque_on and tau_m < 0.0 and tau_l < 0.0
    assert [t.interlock for t in sup.consequential] == ["safe_stop_overpowered"]


@pytest.mark.parametrize("w_m, w_l, twist", [(-60.0, 60.0, 0.5), (350.0, 350.0, 0.0)])
def test_brake_that_may_drive_the_bench_cuts_torque(w_m: float, w_l: float, twist: float) -> None:
    """Encoders that disagree (a twist the shaft cannot hold: a wrong sign), or a bench
    past overspeed: the brake may be what speeds it up, so torque off at once."""
    sup = running()
    sup.trip("shaft_twist", 0.06, 0.05, 0.0, 0)
    sup.apply(0, 0.0, -40.0, 40.0, 0.06, 0.0, 0.0)
    sup.apply(1, DT, w_m, w_l, twist, 0.0, 0.0)
    assert not sup.torque_on
    assert "safe_stop_ramp" in [t.interlock for t in sup.consequential]
