"""The console's full garbage collections happen only at rest (console/collector.py)."""

from __future__ import annotations

import gc

from console.collector import IdleCollector


def test_full_collections_wait_for_the_bench_to_rest_and_for_their_period() -> None:
    now = [0.0]
    collector = IdleCollector(every_s=30.0, clock=lambda: now[0])
    now[0] = 100.0
    assert collector.tick(bench_moving=True) is False  # a run: never, however long ago
    assert collector.tick(bench_moving=False) is True
    now[0] += 29.0
    assert collector.tick(bench_moving=False) is False  # at rest, but too soon
    now[0] += 2.0
    assert collector.tick(bench_moving=False) is True


def test_what_survives_a_collection_at_rest_is_not_scanned_again() -> None:
    """A full collection at rest silences the console while it runs (0.1-1.4 s under
    load): the next one must not scan the same long-lived heap again."""
    now = [100.0]
    collector = IdleCollector(every_s=30.0, clock=lambda: now[0])
    survivor = [object()]  # a long-lived container, as a plot's history is
    now[0] += 31.0
    try:
        assert collector.tick(bench_moving=False) is True
        assert gc.get_freeze_count() > 0
        assert not any(obj is survivor for obj in gc.get_objects())  # out of every generation the collector scans
    finally:
        gc.unfreeze()  # the rest of the test session collects as usual
