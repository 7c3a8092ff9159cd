"""Lock-free single-writer / single-reader ring of signal rows in shared memory.

The loop process is the only writer, the forwarder the only reader. One row holds one
float64 per channel for one cycle. The writer copies a row into the next free slot
(a memoryview slice assignment, i.e. a memcpy, no numpy and no allocation that the
GC tracks) and only *then* publishes the new write count; the reader copies rows out
and only then publishes its read count, so the writer never overwrites a row that
has not been read. A full ring is reported to the writer (``push`` returns False);
nothing is ever overwritten.

Segment layout (native byte order, all counters u64 on their own cache line)::

    0    magic "MBSIGRNG"      8   version            16  capacity (rows)
    24   channel count         32  data offset        40  names length (bytes)
    64   write count (writer)  128 read count (reader) 192 dropped (writer)
    256  channel names, utf-8 JSON list
    data offset (64-aligned): capacity x channels float64, row-major

Counters never wrap in practice (u64 rows); the slot of row ``n`` is ``n & (capacity-1)``.
Stores of aligned 8-byte counters are single machine stores; on x86-64 (TSO) the
data written before the count is visible to the reader before the count is.

This module must not import rerun (the loop process imports it) and imports numpy
only on the reader side.
"""

from __future__ import annotations

import array
import json
import mmap
import os
import secrets
import struct
from collections.abc import Callable, Sequence
from multiprocessing import shared_memory
from typing import TYPE_CHECKING, TypeVar

try:  # POSIX: attach without registering with this process's resource tracker
    import _posixshmem
except ImportError:  # pragma: no cover - Windows
    _posixshmem = None

if TYPE_CHECKING:
    import numpy

_MAGIC = struct.unpack("=Q", b"MBSIGRNG")[0]
_VERSION = 1
_HEADER_BYTES = 256
# indexes of u64 words in the header
_I_MAGIC, _I_VERSION, _I_CAPACITY, _I_NCH, _I_DATA_OFF, _I_NAMES_LEN = 0, 1, 2, 3, 4, 5
_I_WRITE, _I_READ, _I_DROPPED = 8, 16, 24


_Ring = TypeVar("_Ring")


def _align(n: int, to: int = 64) -> int:
    return (n + to - 1) // to * to


class Segment:
    """A named shared-memory segment mapped into this process (shared with `events`).

    The creator uses `multiprocessing.shared_memory.SharedMemory`, so its resource
    tracker removes the segment if the creating process dies without unlinking it.
    Other processes map it with `shm_open` + `mmap` directly: on Python 3.11 attaching
    through `SharedMemory` would register the segment with the *attacher's* resource
    tracker too, which then unlinks it (and warns about a "leak") when that process
    exits, although the owner still uses it.
    """

    def __init__(self, name: str, buf: memoryview, closer, shm: shared_memory.SharedMemory | None) -> None:
        self.name = name
        self.buf = buf
        self._closer = closer
        self._shm = shm

    @classmethod
    def create(cls, name: str, size: int) -> Segment:
        shm = shared_memory.SharedMemory(name=name, create=True, size=size)
        return cls(shm.name, shm.buf, shm.close, shm)

    @classmethod
    def create_ring(cls, make: Callable[[Segment], _Ring], prefix: str, size: int, name: str | None,
                    fill: Callable[[memoryview], None]) -> _Ring:
        """A ring on a new segment: named `name`, else `<prefix>_<pid>_<random>`, `size` bytes,
        written by `fill` (the header's magic last), then handed to `make`. When either
        fails the segment is unmapped and removed again, so nothing is left behind."""
        seg = cls.create(name or f"{prefix}_{os.getpid()}_{secrets.token_hex(4)}", size)
        try:
            fill(seg.buf)
            return make(seg)
        except BaseException:
            seg.close()
            seg.unlink()
            raise

    @classmethod
    def attach_ring(cls, make: Callable[[Segment], _Ring], name: str) -> _Ring:
        """A ring on an existing segment; unmapped again when `make` refuses its header."""
        seg = cls.attach(name)
        try:
            return make(seg)
        except BaseException:
            seg.close()
            raise

    @classmethod
    def attach(cls, name: str) -> Segment:
        if _posixshmem is None:  # pragma: no cover - Windows has no resource tracker issue
            shm = shared_memory.SharedMemory(name=name)
            return cls(shm.name, shm.buf, shm.close, None)
        fd = _posixshmem.shm_open("/" + name.lstrip("/"), os.O_RDWR, mode=0o600)
        try:
            size = os.fstat(fd).st_size
            mm = mmap.mmap(fd, size)
        finally:
            os.close(fd)
        buf = memoryview(mm)

        def closer() -> None:
            buf.release()
            mm.close()

        return cls(name.lstrip("/"), buf, closer, None)

    def close(self) -> None:
        """Unmap; every view derived from `buf` must have been released."""
        if self._closer is not None:
            closer, self._closer = self._closer, None
            closer()

    def unlink(self) -> None:
        """Remove the segment's name; mappings stay valid until closed."""
        if self._shm is not None:
            self._shm.unlink()  # also unregisters it from the resource tracker
            self._shm = None
        elif _posixshmem is not None:
            try:
                _posixshmem.shm_unlink("/" + self.name)
            except FileNotFoundError:
                pass


class SignalRing:
    """Shared-memory ring of float64 rows; see the module docstring for the protocol."""

    name: str
    channels: tuple[str, ...]
    capacity: int

    def __init__(self, segment: Segment, *, owner: bool) -> None:
        """Use `create` or `attach`."""
        self._seg = segment
        self._owner = owner
        hdr = segment.buf[:_HEADER_BYTES].cast("Q")
        try:
            if hdr[_I_MAGIC] != _MAGIC:
                raise ValueError(f"shared memory {segment.name!r} is not a motionbench signal ring")
            if hdr[_I_VERSION] != _VERSION:
                raise ValueError(f"signal ring {segment.name!r} has version {hdr[_I_VERSION]}, expected {_VERSION}")
            n = int(hdr[_I_NCH])
            names_len = int(hdr[_I_NAMES_LEN])
            channels = tuple(json.loads(bytes(segment.buf[_HEADER_BYTES:_HEADER_BYTES + names_len]).decode("utf-8")))
            if len(channels) != n:
                raise ValueError(f"signal ring {segment.name!r}: header says {n} channels, names list {len(channels)}")
            capacity = int(hdr[_I_CAPACITY])
            off = int(hdr[_I_DATA_OFF])
            if capacity < 2 or capacity & (capacity - 1) or off + capacity * n * 8 > len(segment.buf):
                raise ValueError(f"signal ring {segment.name!r}: corrupt header (capacity {capacity})")
            data = segment.buf[off:off + capacity * n * 8].cast("d")
        except BaseException:
            hdr.release()
            raise
        self._hdr = hdr
        self._data = data
        self.name = segment.name
        self.channels = channels
        self.capacity = capacity
        self._n = n
        self._mask = capacity - 1
        # private copies of the counters: only the writer changes the write count and only
        # the reader the read count, so each side keeps its own and publishes it
        self._w = int(hdr[_I_WRITE])
        self._r = int(hdr[_I_READ])
        self._r_seen = self._r  # the writer's last look at the read count
        self._np_rows = None  # the reader's numpy view of the data, made on first read
        self._closed = False

    # ----------------------------------------------------------------- set-up

    @classmethod
    def create(cls, channels: Sequence[str], capacity: int, name: str | None = None) -> SignalRing:
        """Create a new ring (the owner). `capacity` is in rows and a power of two."""
        channels = tuple(channels)
        if not channels:
            raise ValueError("a signal ring needs at least one channel")
        for ch in channels:
            if not isinstance(ch, str) or not ch:
                raise ValueError(f"channel names must be non-empty strings, got {ch!r}")
        if len(set(channels)) != len(channels):
            dupes = sorted({c for c in channels if channels.count(c) > 1})
            raise ValueError(f"duplicate channel names: {', '.join(dupes)}")
        if not isinstance(capacity, int) or capacity < 2 or capacity & (capacity - 1):
            raise ValueError(f"capacity must be a power of two >= 2, got {capacity!r}")
        names = json.dumps(list(channels), ensure_ascii=False).encode("utf-8")
        data_off = _align(_HEADER_BYTES + len(names))
        size = data_off + capacity * len(channels) * 8

        def fill(buf: memoryview) -> None:
            buf[_HEADER_BYTES:_HEADER_BYTES + len(names)] = names
            buf[data_off:size] = bytes(size - data_off)  # touch every page now, not in the loop
            with buf[:_HEADER_BYTES].cast("Q") as hdr:
                hdr[_I_VERSION] = _VERSION
                hdr[_I_CAPACITY] = capacity
                hdr[_I_NCH] = len(channels)
                hdr[_I_DATA_OFF] = data_off
                hdr[_I_NAMES_LEN] = len(names)
                hdr[_I_WRITE] = hdr[_I_READ] = hdr[_I_DROPPED] = 0
                hdr[_I_MAGIC] = _MAGIC  # last: an attacher sees a complete header or none

        return Segment.create_ring(lambda seg: cls(seg, owner=True), "mb_sig", size, name, fill)

    @classmethod
    def attach(cls, name: str) -> SignalRing:
        """Attach to an existing ring by name; channels and capacity come from its header."""
        return Segment.attach_ring(lambda seg: cls(seg, owner=False), name)

    # ----------------------------------------------------------------- writer

    def new_row(self) -> array.array:
        """A zeroed row buffer of the right length, to be reused by the writer every cycle."""
        return array.array("d", bytes(8 * self._n))

    def push(self, row: array.array) -> bool:
        """Copy `row` into the next slot and publish it; False (nothing written) when full."""
        w = self._w
        if w - self._r_seen >= self.capacity:
            self._r_seen = self._hdr[_I_READ]
            if w - self._r_seen >= self.capacity:
                return False
        off = (w & self._mask) * self._n
        self._data[off:off + self._n] = row  # memcpy; raises if row has the wrong length/type
        w += 1
        self._w = w
        self._hdr[_I_WRITE] = w  # publish after the data
        return True

    def write_count(self) -> int:
        """Rows published so far."""
        return self._hdr[_I_WRITE]

    def read_count(self) -> int:
        """Rows the reader has consumed so far."""
        return self._hdr[_I_READ]

    def pending(self) -> int:
        """Rows written and not yet read."""
        return self._hdr[_I_WRITE] - self._hdr[_I_READ]

    def dropped(self) -> int:
        """Rows the writer counted as dropped (ring full in real time)."""
        return self._hdr[_I_DROPPED]

    def note_dropped(self) -> None:
        """Count one dropped row (writer side)."""
        self._hdr[_I_DROPPED] += 1

    # ----------------------------------------------------------------- reader

    def read_available(self, max_rows: int | None = None) -> numpy.ndarray:
        """Copy up to `max_rows` unread rows (n x channels float64) and release their slots."""
        import numpy as np

        if self._closed:  # a clear error, not "operation forbidden on released memoryview"
            raise RuntimeError(f"signal ring {self.name!r} is closed; nothing can be read from it")
        if self._np_rows is None:
            self._np_rows = np.frombuffer(self._data, dtype=np.float64).reshape(self.capacity, self._n)
        r = self._r
        n = self._hdr[_I_WRITE] - r
        if max_rows is not None:
            n = min(n, max_rows)
        if n <= 0:
            return np.empty((0, self._n), dtype=np.float64)
        start = r & self._mask
        end = start + n
        if end <= self.capacity:
            out = self._np_rows[start:end].copy()
        else:
            out = np.concatenate((self._np_rows[start:], self._np_rows[:end - self.capacity]))
        r += n
        self._r = r
        self._hdr[_I_READ] = r  # release after the copy
        return out

    # ----------------------------------------------------------------- life

    @property
    def is_owner(self) -> bool:
        return self._owner

    def close(self) -> None:
        """Unmap the segment in this process (idempotent). The ring is unusable after."""
        if self._closed:
            return
        self._closed = True
        self._np_rows = None
        self._data.release()
        self._hdr.release()
        self._seg.close()

    def unlink(self) -> None:
        """Remove the segment's name (the owner, once both sides are done; idempotent)."""
        self._seg.unlink()

    def __enter__(self) -> SignalRing:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"SignalRing({self.name!r}, {len(self.channels)} channels, capacity {self.capacity})"

