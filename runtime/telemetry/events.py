"""Rare, variable-size events from the loop to the forwarder, in shared memory.

Start, stop, parameter change, trip, fault, reset: a few per run, not one per cycle.
Same single-writer / single-reader scheme as `ring.SignalRing`, with fixed-size slots
of `slot_size` bytes: a u32 payload length followed by one JSON object (utf-8)::

    {"cycle": 1234, "time_s": 0.1234, "kind": "trip", "text": "...", "data": {...}}

An event whose record does not fit is shortened so that the slot always holds one
valid JSON record: the text is cut (on a character boundary, ending in "…"), and if
even an empty text does not leave room, `data` is replaced by {"truncated_bytes": n};
such a record carries `"truncated": true`.

Header (u64 words): magic, version, capacity, slot size; write count, read count and
dropped each on their own cache line; slots from byte 256.

This module must not import rerun (the loop process imports it).
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass, field
from typing import Any

from .ring import Segment

_MAGIC = struct.unpack("=Q", b"MBEVTRNG")[0]
_VERSION = 1
_HEADER_BYTES = 256
_I_MAGIC, _I_VERSION, _I_CAPACITY, _I_SLOT = 0, 1, 2, 3
_I_WRITE, _I_READ, _I_DROPPED = 8, 16, 24
_LEN = struct.Struct("=I")
_ELLIPSIS = "…"
_MAX_KIND_CHARS = 32

WARN_KINDS = frozenset({"trip", "fault"})


@dataclass(frozen=True)
class Event:
    """One event of the loop at a given cycle."""

    cycle: int
    time_s: float
    kind: str  # "start", "stop", "parameter", "trip", "fault", "reset", ...
    text: str = ""
    data: dict[str, Any] = field(default_factory=dict)
    truncated: bool = False  # set on the reading side when the record had to be shortened


def _jsonable(obj: Any) -> Any:
    item = getattr(obj, "item", None)  # numpy scalars, without importing numpy
    if callable(item):
        try:
            return item()
        except (TypeError, ValueError):
            pass
    return str(obj)


def _finite(obj: Any) -> Any:
    """Replace non-finite floats (not valid JSON) by strings, recursively."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return str(obj)
    if isinstance(obj, dict):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


_ENCODER = json.JSONEncoder(ensure_ascii=False, separators=(",", ":"), allow_nan=False, default=_jsonable)


def _dumps(rec: dict[str, Any]) -> bytes:
    try:
        text = _ENCODER.encode(rec)
    except ValueError:  # NaN or infinity somewhere
        text = _ENCODER.encode(_finite(rec))
    return text.encode("utf-8")


def encode_event(event: Event, limit: int) -> bytes:
    """The JSON record of `event`, at most `limit` bytes, always valid JSON."""
    time_s = float(event.time_s)
    rec: dict[str, Any] = {
        "cycle": int(event.cycle),
        "time_s": time_s if math.isfinite(time_s) else 0.0,
        "kind": str(event.kind)[:_MAX_KIND_CHARS],
        "text": str(event.text),
        "data": event.data if isinstance(event.data, dict) else {"value": event.data},
    }
    out = _dumps(rec)
    if len(out) <= limit:
        return out
    full_len = len(out)
    text = rec["text"]
    rec["truncated"] = True
    rec["text"] = ""
    if len(_dumps(rec)) + len(_ELLIPSIS.encode()) > limit:
        rec["data"] = {"truncated_bytes": full_len}
    base = len(_dumps(rec))  # record with an empty text
    room = limit - base - len(_ELLIPSIS.encode())
    if room < 0:  # only with tiny slots and long multi-byte kinds; stay valid anyway
        rec["data"] = {}
        rec["kind"] = rec["kind"][:8]
        room = limit - len(_dumps(rec)) - len(_ELLIPSIS.encode())
        if room < 0:
            return _dumps({"cycle": rec["cycle"], "truncated": True})
    # every character costs at least one byte, so cutting the excess in characters
    # lands at or below the limit; a few passes at most when escapes are involved
    keep = min(len(text), room)
    while True:
        rec["text"] = text[:keep] + _ELLIPSIS
        out = _dumps(rec)
        excess = len(out) - limit
        if excess <= 0:
            return out
        keep = max(0, keep - excess)


def decode_event(payload: bytes) -> Event:
    """Inverse of `encode_event`."""
    rec = json.loads(payload.decode("utf-8"))
    data = rec.get("data", {})
    return Event(
        cycle=int(rec.get("cycle", 0)),
        time_s=float(rec.get("time_s", 0.0)),
        kind=str(rec.get("kind", "")),
        text=str(rec.get("text", "")),
        data=data if isinstance(data, dict) else {"value": data},
        truncated=bool(rec.get("truncated", False)),
    )


class EventRing:
    """Shared-memory ring of fixed-size event slots (single writer, single reader)."""

    name: str
    capacity: int
    slot_size: int

    def __init__(self, segment: Segment, *, owner: bool) -> None:
        """Use `create` or `attach`."""
        hdr = segment.buf[:_HEADER_BYTES].cast("Q")
        try:
            if hdr[_I_MAGIC] != _MAGIC:
                raise ValueError(f"shared memory {segment.name!r} is not a motionbench event ring")
            if hdr[_I_VERSION] != _VERSION:
                raise ValueError(f"event ring {segment.name!r} has version {hdr[_I_VERSION]}, expected {_VERSION}")
            cap, slot = int(hdr[_I_CAPACITY]), int(hdr[_I_SLOT])
            if cap < 2 or cap & (cap - 1) or slot < 128 or _HEADER_BYTES + cap * slot > len(segment.buf):
                raise ValueError(f"event ring {segment.name!r}: corrupt header")
        except BaseException:
            hdr.release()
            raise
        self._seg = segment
        self._owner = owner
        self._hdr = hdr
        self.name = segment.name
        self.capacity = int(hdr[_I_CAPACITY])
        self.slot_size = int(hdr[_I_SLOT])
        self._mask = self.capacity - 1
        self._w = int(hdr[_I_WRITE])
        self._r = int(hdr[_I_READ])
        self._closed = False

    @classmethod
    def create(cls, capacity: int = 256, slot_size: int = 512, name: str | None = None) -> EventRing:
        """Create a new event ring (the owner); `capacity` slots, a power of two."""
        if not isinstance(capacity, int) or capacity < 2 or capacity & (capacity - 1):
            raise ValueError(f"capacity must be a power of two >= 2, got {capacity!r}")
        if not isinstance(slot_size, int) or slot_size < 128 or slot_size % 8:
            raise ValueError(f"slot_size must be a multiple of 8 and >= 128, got {slot_size!r}")
        size = _HEADER_BYTES + capacity * slot_size

        def fill(buf: memoryview) -> None:
            buf[_HEADER_BYTES:size] = bytes(size - _HEADER_BYTES)
            with buf[:_HEADER_BYTES].cast("Q") as hdr:
                hdr[_I_VERSION] = _VERSION
                hdr[_I_CAPACITY] = capacity
                hdr[_I_SLOT] = slot_size
                hdr[_I_WRITE] = hdr[_I_READ] = hdr[_I_DROPPED] = 0
                hdr[_I_MAGIC] = _MAGIC  # last: an attacher sees a complete header or none

        return Segment.create_ring(lambda seg: cls(seg, owner=True), "mb_evt", size, name, fill)

    @classmethod
    def attach(cls, name: str) -> EventRing:
        """Attach to an existing event ring by name."""
        return Segment.attach_ring(lambda seg: cls(seg, owner=False), name)

    # ----------------------------------------------------------------- writer

    def push(self, event: Event) -> bool:
        """Write `event` into the next slot and publish it; False (not written) when full."""
        w = self._w
        if w - self._hdr[_I_READ] >= self.capacity:
            return False
        payload = encode_event(event, self.slot_size - _LEN.size)
        off = _HEADER_BYTES + (w & self._mask) * self.slot_size
        buf = self._seg.buf
        buf[off + _LEN.size:off + _LEN.size + len(payload)] = payload
        _LEN.pack_into(buf, off, len(payload))
        w += 1
        self._w = w
        self._hdr[_I_WRITE] = w  # publish after the slot
        return True

    def write_count(self) -> int:
        return self._hdr[_I_WRITE]

    def dropped(self) -> int:
        """Events the writer counted as dropped."""
        return self._hdr[_I_DROPPED]

    def note_dropped(self) -> None:
        self._hdr[_I_DROPPED] += 1

    # ----------------------------------------------------------------- reader

    def read_available(self, max_events: int | None = None) -> list[Event]:
        """Decode the unread events (oldest first) and release their slots."""
        r = self._r
        n = self._hdr[_I_WRITE] - r
        if max_events is not None:
            n = min(n, max_events)
        buf = self._seg.buf
        out: list[Event] = []
        for i in range(r, r + max(n, 0)):
            off = _HEADER_BYTES + (i & self._mask) * self.slot_size
            (length,) = _LEN.unpack_from(buf, off)
            length = min(length, self.slot_size - _LEN.size)
            payload = bytes(buf[off + _LEN.size:off + _LEN.size + length])
            try:
                out.append(decode_event(payload))
            except (ValueError, UnicodeDecodeError):  # never written like that; do not stop the reader
                out.append(Event(0, 0.0, "corrupt", payload.decode("utf-8", "replace")))
        if n > 0:
            self._r = r + n
            self._hdr[_I_READ] = r + n
        return out

    def pending(self) -> int:
        return self._hdr[_I_WRITE] - self._hdr[_I_READ]

    # ----------------------------------------------------------------- life

    def close(self) -> None:
        """Unmap the segment in this process (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._hdr.release()
        self._seg.close()

    def unlink(self) -> None:
        """Remove the segment's name (the owner, once both sides are done; idempotent)."""
        self._seg.unlink()

    @property
    def is_owner(self) -> bool:
        return self._owner

    def __enter__(self) -> EventRing:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"EventRing({self.name!r}, capacity {self.capacity}, slot {self.slot_size} B)"
