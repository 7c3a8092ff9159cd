"""The following-error window of a velocity experiment judges the recent lag, not the
integrator's steady state (runtime/safety/interlocks.py: FollowingError)."""

from __future__ import annotations

import math

from runtime import channels as ch
from runtime.safety.interlocks import FollowingError

DT = 0.001


def window() -> FollowingError:
    return FollowingError(min_rad=1.0, max_rad=5.0, top_speed_rad_s=345.0, dt_s=DT)


def row(velocity_error: float, velocity_ref: float = 20.0) -> list[float]:
    values = [0.0] * len(ch.CHANNELS)
    values[ch.ERR_VEL], values[ch.CTRL_VREF] = velocity_error, velocity_ref
    return values


def test_a_stuck_motor_trips_within_its_lag_window() -> None:
    fe = window()
    # 10 rad/s behind: the leaky lag tends to 10 * 0.25 = 2.5 rad, past 1 rad after
    # t = -0.25 ln(1 - 1/2.5) = 0.128 s
    expected = -FollowingError.LAG_WINDOW_S * math.log(1.0 - 1.0 / (10.0 * FollowingError.LAG_WINDOW_S))
    for k in range(1000):
        found = fe.check(False, row(10.0))
        if found:
            break
    assert found is not None and found[0] == "following_error"
    assert abs(k * DT - expected) < 0.005


def test_a_lag_the_loop_has_caught_up_with_does_not_trip() -> None:
    # a ramp transient that a PI loop recovers from: error 6 rad/s decaying in 0.2 s.
    # Its plain integral is 1.2 rad (the integrator then holds that forever against
    # friction); the lag over the last 0.25 s never reaches the 1 rad window.
    fe = window()
    plain = 0.0
    for k in range(5000):
        error = 6.0 * math.exp(-k * DT / 0.2)
        plain += error * DT
        assert fe.check(False, row(error)) is None
    assert plain > 1.0 and abs(fe.integrated_rad) < 1e-3


def test_a_position_experiment_judges_its_position_error() -> None:
    fe = window()
    values = row(0.0, velocity_ref=0.0)
    values[ch.ERR_POS] = 1.5
    assert fe.check(True, values) == ("following_error", 1.5, 1.0)
