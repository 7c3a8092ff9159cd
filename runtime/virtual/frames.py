"""EtherCAT frames and datagrams (ETG.1000.4), parsed and built without a socket.

Frame: Ethernet header (14 bytes, EtherType 0x88A4), EtherCAT header (UINT16:
length 11 bits, reserved 1, type 4 bits = 1 for datagrams), then datagrams:

    cmd UINT8 | idx UINT8 | address UINT32 (ADP UINT16, ADO UINT16 or a logical address)
    | len 11 bits, reserved 3, circulating 1, more-follows 1 (UINT16) | IRQ UINT16
    | data[len] | working counter UINT16
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

ETHERTYPE_ECAT = 0x88A4
ETH_HEADER = 14
ECAT_HEADER = 2
DATAGRAM_HEADER = 10

# datagram commands (ETG.1000.4 table 14)
NOP, APRD, APWR, APRW, FPRD, FPWR, FPRW, BRD, BWR, BRW, LRD, LWR, LRW, ARMW, FRMW = range(15)
COMMAND_NAMES = ("NOP", "APRD", "APWR", "APRW", "FPRD", "FPWR", "FPRW", "BRD", "BWR", "BRW",
                 "LRD", "LWR", "LRW", "ARMW", "FRMW")
READS = {APRD, FPRD, BRD, LRD}
WRITES = {APWR, FPWR, BWR, LWR}
READ_WRITES = {APRW, FPRW, BRW, LRW}
AUTO_INCREMENT = {APRD, APWR, APRW, ARMW}
CONFIGURED = {FPRD, FPWR, FPRW, FRMW}
BROADCAST = {BRD, BWR, BRW}
LOGICAL = {LRD, LWR, LRW}

_DG = struct.Struct("<BBHHHH")
_HEAD, _WKC = struct.Struct("<BBHH"), struct.Struct("<H")


class FrameError(ValueError):
    """A frame that is not a well-formed EtherCAT frame; the virtual line drops it."""


@dataclass(slots=True)
class Datagram:
    """One datagram, mutable: slaves change data, wkc and (auto-increment) adp in place."""

    cmd: int
    idx: int
    adp: int  # position / station address, or the low word of a logical address
    ado: int  # register offset, or the high word of a logical address
    data: bytearray
    wkc: int = 0
    irq: int = 0
    more: bool = False
    circulating: bool = False
    offset: int = 0  # where the datagram starts in the payload it was parsed from

    @property
    def logical_address(self) -> int:
        return self.adp | (self.ado << 16)

    def name(self) -> str:
        return COMMAND_NAMES[self.cmd] if self.cmd < len(COMMAND_NAMES) else f"cmd {self.cmd}"


def parse_datagrams(payload: bytes) -> list[Datagram]:
    """The datagrams of an EtherCAT payload (after the Ethernet header)."""
    if len(payload) < ECAT_HEADER:
        raise FrameError("frame shorter than the EtherCAT header")
    header = int.from_bytes(payload[:2], "little")
    length, kind = header & 0x07FF, header >> 12
    if kind != 1:
        raise FrameError(f"EtherCAT header type {kind} is not 1 (datagrams)")
    end = ECAT_HEADER + length
    if end > len(payload):
        raise FrameError(f"EtherCAT length {length} exceeds the frame ({len(payload) - 2} bytes)")
    datagrams, at, more = [], ECAT_HEADER, True
    while more:
        if at + DATAGRAM_HEADER + 2 > end:
            raise FrameError("datagram header runs past the EtherCAT length")
        cmd, idx, adp, ado, flags, irq = _DG.unpack_from(payload, at)
        size = flags & 0x07FF
        more = bool(flags & 0x8000)
        start = at + DATAGRAM_HEADER
        if start + size + 2 > end:
            raise FrameError(f"datagram of {size} bytes runs past the EtherCAT length")
        data = bytearray(payload[start:start + size])
        wkc = int.from_bytes(payload[start + size:start + size + 2], "little")
        datagrams.append(Datagram(cmd, idx, adp, ado, data, wkc, irq, more, bool(flags & 0x4000), at))
        at = start + size + 2
    return datagrams


def build_payload(datagrams: list[Datagram]) -> bytes:
    """The EtherCAT payload (header and datagrams) of `datagrams`."""
    body = bytearray()
    for i, d in enumerate(datagrams):
        flags = len(d.data) | (0x4000 if d.circulating else 0) | (0x8000 if i < len(datagrams) - 1 else 0)
        body += _DG.pack(d.cmd, d.idx, d.adp, d.ado, flags, d.irq) + d.data + d.wkc.to_bytes(2, "little")
    return (len(body) | 0x1000).to_bytes(2, "little") + bytes(body)


def write_back(payload: bytearray, datagrams: list[Datagram]) -> None:
    """Put the served datagrams back into the payload they were parsed from (same layout,
    as a slave changes a frame passing it): index, address, data and working counter."""
    for d in datagrams:
        _HEAD.pack_into(payload, d.offset, d.cmd, d.idx, d.adp, d.ado)
        end = d.offset + DATAGRAM_HEADER + len(d.data)
        payload[d.offset + DATAGRAM_HEADER:end] = d.data
        _WKC.pack_into(payload, end, d.wkc)


def reply_ethernet_header(request: bytes) -> bytes:
    """The Ethernet header of the returning frame (`mark_returning` on a copy)."""
    header = bytearray(request[:ETH_HEADER])
    mark_returning(header)
    return bytes(header)


def mark_returning(frame: bytearray) -> None:
    """Mark a frame, in place, as returning towards the master.

    An ESC forwards the frame unchanged except that port 0 sets bit 1 of the first
    source address byte (locally administered) when the frame leaves towards the
    master; SOEM reads that word to tell the primary from the secondary port.
    """
    frame[6] |= 0x02
