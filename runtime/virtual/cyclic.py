"""The line's cyclic frame, compiled: what one process-data frame does, worked out once.

A master sends the same process-data frame every cycle: one LRW (or LRD / LWR) datagram
of the same logical address and length, only its index changing. For such a frame the
general path (`Line.process`: parse into datagrams, ask every ESC's FMMUs, write back)
gives the same copies every time, so `CyclicPlan` keeps them: per slave the byte ranges
between the frame and the ESC memory and the working counter the frame collects. It
holds while the frame's header (EtherCAT length, command, address, length and flags) and
every ESC's SyncManager/FMMU configuration (`Esc.layout_changes`) are those it was made for;
any other frame, a changed configuration or an armed fault injection takes the general
path, which makes a new plan.

The order is the general path's: outputs of every slave taken from the frame as it
passes, then the drives' cycle, then every slave's inputs put into the frame.
"""

from __future__ import annotations

import struct
from collections.abc import Callable

from runtime.virtual import frames as f
from runtime.virtual.esc import Esc

# EtherCAT header, command, (index skipped), address, length and flags of the first datagram
_KEY = struct.Struct("<HBxIH")
_WKC = struct.Struct("<H")


class CyclicPlan:
    """The copies and the working counter of one cyclic frame shape."""

    __slots__ = ("key", "layout_changes", "writes", "reads", "written", "wkc_at", "wkc_add")

    def __init__(self, payload: memoryview | bytes, datagram: f.Datagram, escs: list[Esc]) -> None:
        self.key = _KEY.unpack_from(payload, 0)
        self.layout_changes = Esc.layout_changes  # any SM/FMMU write since makes a new plan
        start, size, cmd = datagram.offset + f.DATAGRAM_HEADER, len(datagram.data), datagram.cmd
        address = datagram.logical_address
        self.writes: list[tuple[bytearray, int, int, int, int]] = []  # (memory, from, to, frame from, frame to)
        self.reads: list[tuple[bytearray, int, int, int, int]] = []
        self.written: list[Esc] = []  # the slaves whose outputs the frame carries
        self.wkc_at, self.wkc_add = start + size, 0
        for esc in escs:
            if cmd != f.LRD:
                hits = esc.logical_plan(2, address, size)
                self.writes += [(esc.mem, m, m + n, start + o, start + o + n) for o, m, n in hits]
                self.written += [esc] if hits else []
                self.wkc_add += (2 if cmd == f.LRW else 1) if hits else 0
            if cmd != f.LWR:
                hits = esc.logical_plan(1, address, size)
                self.reads += [(esc.mem, m, m + n, start + o, start + o + n) for o, m, n in hits]
                self.wkc_add += 1 if hits else 0

    @staticmethod
    def fits(payload: memoryview | bytes) -> bool:
        """Whether a frame is one logical datagram and nothing else (a frame a plan can serve)."""
        if len(payload) < f.ECAT_HEADER + f.DATAGRAM_HEADER + 2:
            return False
        _, cmd, _, flags = _KEY.unpack_from(payload, 0)
        return cmd in f.LOGICAL and not flags & 0x8000

    def matches(self, payload: memoryview) -> bool:
        """Whether this plan serves `payload`: the same ESC configurations, long enough for its
        datagram, the same frame header (a short or malformed frame is the general path's to
        refuse)."""
        return (Esc.layout_changes == self.layout_changes and len(payload) >= self.wkc_at + 2
                and _KEY.unpack_from(payload, 0) == self.key)

    def serve(self, payload: memoryview, now_s: float, cycle: Callable[[], None]) -> None:
        """The frame passing the line, in place: every slave's outputs taken from it, the
        drives' `cycle`, every slave's inputs and the working counter it collected put into
        it. One call per frame (on a shared machine each call of the cycle runs cold after
        the drives' sleep, benchmarks/bench_ethercat.py)."""
        for memory, start, end, frame_start, frame_end in self.writes:
            memory[start:end] = payload[frame_start:frame_end]
        for esc in self.written:
            esc.outputs_seen, esc.last_output_s = True, now_s
        cycle()
        for memory, start, end, frame_start, frame_end in self.reads:
            payload[frame_start:frame_end] = memory[start:end]
        at = self.wkc_at
        _WKC.pack_into(payload, at, (_WKC.unpack_from(payload, at)[0] + self.wkc_add) & 0xFFFF)
