"""The console's full garbage collections happen only at rest (console/collector.py)."""

from __future__ import annotations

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
