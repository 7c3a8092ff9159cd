"""The decimated status a console reads: latest signals, lateness percentiles,
tunable values following parameter events."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from runtime.channels import CHANNELS, INDEX
from runtime.livestatus import LIVE_CHANNELS, TIMING_WINDOW, LiveStatus
from runtime.presets import load_preset
from runtime.telemetry.events import Event


def rows(n: int, start: int = 0) -> np.ndarray:
    block = np.zeros((n, len(CHANNELS)))
    cycles = np.arange(start, start + n)
    block[:, INDEX["time_s"]] = cycles * 1e-3
    block[:, INDEX["motor.velocity_rad_s"]] = cycles * 0.5
    block[:, INDEX["timing.lateness_us"]] = cycles % 100  # 0..99 us, uniform
    block[:, INDEX["timing.overruns"]] = cycles // 1000
    return block


def test_latest_values_and_percentiles_over_the_window() -> None:
    live = LiveStatus(load_preset("velocity-pi"))
    assert live.as_status()["timing"]["lateness_p99_us"] is None  # nothing yet
    live.on_rows(rows(1000))
    live.on_rows(rows(TIMING_WINDOW, start=1000))
    status = live.as_status()
    assert set(status["signals"]) == set(LIVE_CHANNELS)
    last = 1000 + TIMING_WINDOW - 1
    assert status["signals"]["motor.velocity_rad_s"] == last * 0.5
    timing = status["timing"]
    assert timing["window_cycles"] == TIMING_WINDOW and timing["rows"] == 1000 + TIMING_WINDOW
    assert_allclose(timing["lateness_p50_us"], 49.5)
    assert_allclose(timing["lateness_p99_us"], np.percentile(np.arange(1000, last + 1) % 100, 99))
    assert timing["overruns"] == last // 1000


def test_non_finite_values_become_null_for_json() -> None:
    live = LiveStatus(load_preset("velocity-pi"))
    block = rows(3)
    block[-1, INDEX["shaft.twist_rad"]] = np.nan
    live.on_rows(block)
    assert live.as_status()["signals"]["shaft.twist_rad"] is None


def test_tunables_start_at_the_preset_and_follow_parameter_events() -> None:
    live = LiveStatus(load_preset("position-cascade"))
    assert live.as_status()["tunable"]["controller.position.kp"] == {"min": 0.0, "max": 60.0, "value": 15.0}
    live.on_events([Event(10, 0.01, "parameter", "controller.position.kp = 20",
                          {"path": "controller.position.kp", "value": 20.0}),
                    Event(11, 0.011, "stop", "stop requested", {})])
    assert live.as_status()["tunable"]["controller.position.kp"]["value"] == 20.0
    assert live.as_status()["tunable"]["controller.velocity.kp"]["value"] == 0.04


def test_the_envelope_keeps_min_and_max_of_every_cycle_per_bucket() -> None:
    live = LiveStatus(load_preset("velocity-pi"))
    block = rows(300)  # 0.3 s at 1 kHz: six buckets of 50 ms
    t = block[:, INDEX["time_s"]]
    block[:, INDEX["load.velocity_rad_s"]] = 100 + 5 * np.sin(2 * np.pi * 17 * t)
    live.on_rows(block[:120])
    live.on_rows(block[120:])  # a bucket split across two drained blocks
    envelope = live.as_status()["envelope"]
    assert envelope["buckets"] == [0, 1, 2, 3, 4, 5]
    lows, highs = envelope["min"]["load.velocity_rad_s"], envelope["max"]["load.velocity_rad_s"]
    for n in range(6):
        part = block[50 * n:50 * (n + 1), INDEX["load.velocity_rad_s"]]
        assert (lows[n], highs[n]) == (part.min(), part.max())
    assert max(highs) - min(lows) > 9.5  # the 17 Hz swing, which a 10 Hz sample of the latest row aliases
