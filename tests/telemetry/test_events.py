"""EventRing: round trip, safe truncation to a valid JSON record, full ring."""

from __future__ import annotations

import json
import multiprocessing as mp
import struct

import pytest

from runtime.telemetry.events import Event, EventRing, encode_event

EVENTS = [
    Event(0, 0.0, "start", "run started", {"preset": "step_1rad"}),
    Event(1500, 0.15, "parameter", "kp 1.5 -> 2.0", {"name": "kp", "old": 1.5, "new": 2.0}),
    Event(2000, 0.2, "trip", "overspeed 312 rad/s > 300", {"limit": "overspeed", "value": 312.0}),
    Event(2001, 0.2001, "fault", "drive 2: 0x7500", {"code": 0x7500}),
    Event(2500, 0.25, "reset", "", {}),
    Event(3000, 0.3, "stop", "operator: é ✓ \"quoted\" \\ \n newline", {"nested": {"a": [1, 2, 3]}}),
]


@pytest.fixture
def ring():
    r = EventRing.create(8)
    yield r
    r.close()
    r.unlink()


def _child_push(name: str, result) -> None:
    ring = EventRing.attach(name)
    try:
        result.put([ring.push(e) for e in EVENTS])
    finally:
        ring.close()


def test_roundtrip_across_a_spawned_process(ring):
    ctx = mp.get_context("spawn")
    result = ctx.Queue()
    child = ctx.Process(target=_child_push, args=(ring.name, result))
    child.start()
    pushed = result.get(timeout=60)
    child.join(60)
    assert child.exitcode == 0
    assert pushed == [True] * len(EVENTS)
    got = ring.read_available()
    assert got == EVENTS  # frozen dataclasses compare field by field
    assert ring.read_available() == []


def test_long_text_is_cut_to_a_valid_json_record(ring):
    text = ("overspeed é✓ \"q\" \\ \n\t" + "x" * 50 + "🙂") * 200  # escapes and multi-byte chars
    ev = Event(7, 0.0007, "trip", text, {"limit": "overspeed"})
    assert ring.push(ev)
    # the slot itself: length-prefixed JSON that parses, within the slot
    raw = bytes(ring._seg.buf[256:256 + ring.slot_size])
    (length,) = struct.unpack_from("=I", raw)
    assert length <= ring.slot_size - 4
    rec = json.loads(raw[4:4 + length].decode("utf-8"))
    assert rec["truncated"] is True
    assert rec["cycle"] == 7 and rec["kind"] == "trip"
    assert rec["data"] == {"limit": "overspeed"}  # small data is kept whole
    assert rec["text"].endswith("…")
    assert text.startswith(rec["text"][:-1])
    assert len(rec["text"]) > 100  # cut to fit, not emptied
    [back] = ring.read_available()
    assert back.truncated and back.kind == "trip" and back.cycle == 7
    assert back.text == rec["text"]


def test_huge_data_is_replaced_and_the_record_stays_valid():
    limit = 508
    ev = Event(9, 1.0, "parameter", "many", {"table": list(range(10_000))})
    payload = encode_event(ev, limit)
    assert len(payload) <= limit
    rec = json.loads(payload)
    assert rec["truncated"] is True
    assert "truncated_bytes" in rec["data"]
    assert rec["text"].startswith("many")


@pytest.mark.parametrize("limit", [124, 200, 508, 1020])
@pytest.mark.parametrize("n", [0, 1, 50, 51, 52, 200, 3000])
def test_every_length_fits_any_slot(limit, n):
    for ch in ("a", "é", "🙂", "\"", "\u0001"):
        payload = encode_event(Event(123456789, 12.345, "k" * 40, ch * n, {"v": 1}), limit)
        assert len(payload) <= limit
        json.loads(payload.decode("utf-8"))


def test_non_finite_and_odd_values_still_give_json(ring):
    class Thing:
        def __str__(self) -> str:
            return "thing"

    assert ring.push(Event(1, float("nan"), "parameter", "x", {"nan": float("nan"), "inf": float("inf"), "o": Thing()}))
    [back] = ring.read_available()
    assert back.data == {"nan": "nan", "inf": "inf", "o": "thing"}
    assert back.time_s == 0.0


def test_full_ring_refuses_and_overwrites_nothing(ring):
    for i in range(ring.capacity):
        assert ring.push(Event(i, i * 0.1, "parameter", f"p{i}", {"i": i}))
    assert not ring.push(Event(99, 9.9, "trip", "lost", {}))
    assert ring.write_count() == ring.capacity
    ring.note_dropped()
    assert ring.dropped() == 1
    got = ring.read_available(max_events=3)
    assert [e.cycle for e in got] == [0, 1, 2]
    assert ring.push(Event(100, 10.0, "trip", "after", {}))
    got = ring.read_available()
    assert [e.cycle for e in got] == [*range(3, ring.capacity), 100]
    assert got[-1].text == "after"


def test_attach_sees_the_geometry(ring):
    other = EventRing.attach(ring.name)
    try:
        assert (other.capacity, other.slot_size) == (ring.capacity, ring.slot_size)
    finally:
        other.close()


@pytest.mark.parametrize("kwargs", [{"capacity": 3}, {"capacity": 8, "slot_size": 100}, {"capacity": 8, "slot_size": 513}])
def test_geometry_is_validated(kwargs):
    with pytest.raises(ValueError):
        EventRing.create(**kwargs)
