"""SignalRing: real shared memory, a real second process ('spawn') attaching by name."""

from __future__ import annotations

import array
import multiprocessing as mp
import subprocess
import sys
import textwrap
import time
from multiprocessing import shared_memory

import numpy as np
import pytest

from runtime.telemetry.ring import SignalRing

CHANNELS = ("cycle", "time_s", "motor.position_rad", "motor.velocity_rad_s", "load.velocity_rad_s",
            "motor.torque_cmd_nm", "shaft.twist_rad", "timing.lateness_us")


def row_values(i: int, n: int) -> list[float]:
    """Distinct, non-trivial float64 values for row i (every bit matters)."""
    return [float(i)] + [i * 1e-4 + k / 3.0 + (-1.0) ** k * 1e-300 * k for k in range(1, n)]


def _writer(name: str, n_rows: int, expect: tuple[str, ...], result, full_seen) -> None:
    """Child process: attach by name and push rows 0..n_rows-1, blocking on a full ring."""
    ring = SignalRing.attach(name)
    try:
        if ring.channels != expect:
            result.put(f"channels {ring.channels!r}")
            return
        row = ring.new_row()
        n = len(ring.channels)
        full = 0
        for i in range(n_rows):
            vals = row_values(i, n)
            for k in range(n):
                row[k] = vals[k]
            while not ring.push(row):  # as fast as possible: block and retry
                full += 1
                full_seen.set()
        result.put(("ok", full, ring.write_count()))
    except BaseException as exc:  # report to the parent instead of dying silently
        result.put(repr(exc))
    finally:
        ring.close()


@pytest.fixture
def ring():
    r = SignalRing.create(CHANNELS, 64)
    yield r
    r.close()
    r.unlink()


def _push(r: SignalRing, i: int) -> bool:
    row = r.new_row()
    row[:] = array.array("d", row_values(i, len(r.channels)))
    return r.push(row)


def test_roundtrip_across_a_spawned_process_every_row_once_in_order():
    n_rows = 30_000
    ring = SignalRing.create(CHANNELS, 64)  # small: the writer laps the ring ~470 times
    ctx = mp.get_context("spawn")
    result = ctx.Queue()
    full_seen = ctx.Event()
    child = ctx.Process(target=_writer, args=(ring.name, n_rows, CHANNELS, result, full_seen))
    child.start()
    try:
        # let the writer run into a full ring once before reading, so back-pressure is exercised
        assert full_seen.wait(60)
        assert ring.write_count() == ring.capacity
        got = []
        total = 0
        sizes = [1, 7, 64, 3, 1000]
        k = 0
        while total < n_rows:
            block = ring.read_available(sizes[k % len(sizes)])
            k += 1
            if k % 100 == 0:
                time.sleep(0.0005)  # now and then let the writer catch up and fill the ring
            if len(block):
                got.append(block)
                total += len(block)
            elif not child.is_alive():
                break
        status = result.get(timeout=30)
        child.join(30)
    finally:
        if child.is_alive():
            child.kill()
        ring.close()
        ring.unlink()
    assert status[0] == "ok", status
    assert status[2] == n_rows
    assert child.exitcode == 0
    rows = np.concatenate(got)
    assert rows.shape == (n_rows, len(CHANNELS))
    expected = np.array([row_values(i, len(CHANNELS)) for i in range(n_rows)])
    # bit-exact, every row exactly once and in order (a count published before its data
    # would show a row of the previous lap here)
    assert np.array_equal(rows.view(np.uint64), expected.view(np.uint64))
    assert status[1] > 0, "the writer never found the ring full: the test did not exercise back-pressure"


def test_full_ring_refuses_and_overwrites_nothing(ring):
    for i in range(ring.capacity):
        assert _push(ring, i)
    assert ring.write_count() == ring.capacity
    for i in range(5):
        assert not _push(ring, 1000 + i)
    assert ring.write_count() == ring.capacity  # nothing published
    reader = SignalRing.attach(ring.name)
    try:
        first = reader.read_available(3)
        assert first[:, 0].tolist() == [0, 1, 2]
        for i in range(3):  # exactly the freed slots
            assert _push(ring, ring.capacity + i)
        assert not _push(ring, 999)
        rest = reader.read_available(10_000)
        assert rest[:, 0].tolist() == list(range(3, ring.capacity + 3))
        expected = np.array([row_values(i, len(CHANNELS)) for i in range(3, ring.capacity + 3)])
        assert np.array_equal(rest, expected)
        assert reader.read_available(10).shape == (0, len(CHANNELS))
    finally:
        reader.close()


def test_attach_sees_names_capacity_and_counters(ring):
    _push(ring, 0)
    ring.note_dropped()
    ring.note_dropped()
    other = SignalRing.attach(ring.name)
    try:
        assert other.channels == CHANNELS
        assert other.capacity == 64
        assert other.name == ring.name
        assert other.write_count() == 1
        assert other.dropped() == 2
        assert other.pending() == 1
    finally:
        other.close()


def test_non_ascii_channel_names_survive_the_header():
    names = ("cycle", "time_s", "motor.velocity_rad_s", "température.moteur_degc")
    r = SignalRing.create(names, 4)
    try:
        other = SignalRing.attach(r.name)
        assert other.channels == names
        other.close()
    finally:
        r.close()
        r.unlink()


def test_wrap_around_in_uneven_batches():
    r = SignalRing.create(("cycle", "x", "y"), 4)
    try:
        nxt = 0
        seen = []
        batches = [1, 3, 2, 4, 1, 1, 3, 4, 2, 3] * 20
        for b in batches:
            for _ in range(b):
                if _push(r, nxt):
                    nxt += 1
            block = r.read_available(r.capacity)
            seen.extend(block[:, 0].astype(int).tolist())
        assert seen == list(range(nxt))
        assert nxt > 10 * r.capacity
    finally:
        r.close()
        r.unlink()


def test_a_rejected_copy_publishes_nothing(ring):
    """The data is copied before the write count is published: a copy that fails
    (wrong row length) leaves the count, and so the reader, untouched."""
    assert _push(ring, 0)
    with pytest.raises((ValueError, TypeError)):
        ring.push(array.array("d", [1.0] * (len(CHANNELS) + 1)))
    with pytest.raises((ValueError, TypeError)):
        ring.push(array.array("f", [1.0] * len(CHANNELS)))
    assert ring.write_count() == 1
    assert ring.read_available(10)[:, 0].tolist() == [0.0]


def test_attach_refuses_a_foreign_segment():
    foreign = shared_memory.SharedMemory(create=True, size=4096)
    try:
        with pytest.raises(ValueError, match="not a motionbench signal ring"):
            SignalRing.attach(foreign.name)
    finally:
        foreign.close()
        foreign.unlink()


@pytest.mark.parametrize("capacity", [0, 1, 3, 100, 2.0])
def test_capacity_must_be_a_power_of_two(capacity):
    with pytest.raises(ValueError):
        SignalRing.create(("cycle",), capacity)


def test_duplicate_channels_are_refused():
    with pytest.raises(ValueError, match="duplicate"):
        SignalRing.create(("cycle", "a", "a"), 8)


def test_an_attaching_process_exiting_does_not_remove_the_segment(ring):
    """Attaching must not register the segment with the attacher's resource tracker
    (Python 3.11 SharedMemory does), or it is unlinked when that process exits."""
    code = textwrap.dedent(f"""
        from runtime.telemetry.ring import SignalRing
        r = SignalRing.attach({ring.name!r})
        row = r.new_row(); row[0] = 42.0
        assert r.push(row)
        r.close()
    """)
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
    again = SignalRing.attach(ring.name)  # still there
    try:
        assert again.read_available(10)[:, 0].tolist() == [42.0]
    finally:
        again.close()


def test_ring_and_events_modules_import_neither_rerun_nor_numpy():
    code = textwrap.dedent("""
        import sys
        import runtime.telemetry
        from runtime.telemetry.ring import SignalRing
        from runtime.telemetry.events import Event, EventRing
        r = SignalRing.create(("cycle", "x"), 8); row = r.new_row(); r.push(row)
        e = EventRing.create(4); e.push(Event(1, 0.0, "start", "hi", {}))
        bad = sorted(m for m in sys.modules if m.split(".")[0] in ("rerun", "rerun_bindings", "numpy", "pyarrow"))
        r.close(); r.unlink(); e.close(); e.unlink()
        print(",".join(bad))
    """)
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == ""
