"""The pure part of a demo: the playlist's order and the duty limit's rests, against
hand-worked cases."""

from __future__ import annotations

import itertools

import pytest

from runtime.demo.plan import HOUR_S, DutyWindow, PlannedRun, gap_after, playlist
from runtime.demo.schema import Demo


def demo(**fields) -> Demo:
    base = {"name": "d", "description": "a demo", "steps": [{"preset": "velocity-pi"}]}
    return Demo.model_validate({**base, **fields})


def test_each_step_repeats_then_the_list_repeats() -> None:
    d = demo(steps=[{"preset": "a", "repeat": 2}, {"preset": "b"}], repeat=2)
    assert list(playlist(d)) == [PlannedRun(0, 0, 0), PlannedRun(0, 0, 1), PlannedRun(0, 1, 0),
                                 PlannedRun(1, 0, 0), PlannedRun(1, 0, 1), PlannedRun(1, 1, 0)]


def test_forever_never_ends() -> None:
    runs = list(itertools.islice(playlist(demo(repeat="forever", steps=[{"preset": "a"}, {"preset": "b"}])), 101))
    assert len(runs) == 101 and runs[-1] == PlannedRun(50, 0, 0)


def test_labels_name_round_step_and_repetition() -> None:
    assert PlannedRun(0, 1, 0).label() == "r001-s02"
    assert PlannedRun(11, 0, 2).label() == "r012-s01-3"


def test_the_gap_is_the_step_pause_but_never_less_than_the_rest() -> None:
    d = demo(rest_s=3.0, steps=[{"preset": "a", "pause_s": 10}, {"preset": "b", "pause_s": 1}])
    assert gap_after(d, 0) == 10.0
    assert gap_after(d, 1) == 3.0


def test_no_limit_no_rest() -> None:
    window = DutyWindow(None)
    window.record(0.0, 3000.0)
    assert window.rest_before(3000.0, 3000.0) == 0.0


def test_a_run_that_fits_the_hour_starts_at_once() -> None:
    window = DutyWindow(10.0)
    window.record(0.0, 4.0)
    assert window.rest_before(5.0, 6.0) == 0.0  # 4 + 6 = 10 s in the hour ending at 11 s


def test_a_run_that_overruns_waits_until_enough_has_left_the_hour() -> None:
    # 6 s moved in [0, 6]; another 6 s may start only when the hour that ends with it holds at
    # most 4 s of the first run: (s + 6) - 3600 >= 2, so s >= 3596, a rest of 3590 s from t = 6
    window = DutyWindow(10.0)
    window.record(0.0, 6.0)
    assert window.rest_before(6.0, 6.0) == pytest.approx(3590.0, abs=1e-6)


def test_the_rest_keeps_every_hour_within_the_limit() -> None:
    # a run of 3 s every 5 s against 30 s per hour: after the first ten the rests begin, and no
    # hour ending at any moment of the schedule holds more than 30 s
    window, now, runs = DutyWindow(30.0), 0.0, []
    for _ in range(40):
        now += window.rest_before(now, 3.0)
        runs.append((now, now + 3.0))
        window.record(now, now + 3.0)
        now += 5.0
    assert any(b[0] - a[1] > 100.0 for a, b in itertools.pairwise(runs))
    for t in sorted({e for _, e in runs} | {s for s, _ in runs}):
        moved = sum(max(0.0, min(e, t) - max(s, t - HOUR_S)) for s, e in runs)
        assert moved <= 30.0 + 1e-6
