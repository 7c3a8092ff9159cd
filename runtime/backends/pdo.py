"""CiA 402 Cyclic Synchronous Torque process data: layout, packing and unit scaling.

Pure builders in the style of moteus's `make_*` functions: they return bytes and take
no bus, so they are tested byte for byte. The EtherCAT backend and the virtual drives
share them, so both ends agree on the layout by construction.

Layout (all little-endian, as EtherCAT is):

RxPDO 0x1600, master -> drive, SyncManager 2 (7 bytes)
    0x6040:00 controlword        UINT16
    0x6071:00 target torque      INT16   per mille of rated torque (0x6076)
    0x60B2:00 torque offset      INT16   per mille of rated torque
    0x6060:00 modes of operation INT8    10 = cyclic synchronous torque

TxPDO 0x1A00, drive -> master, SyncManager 3 (14 bytes)
    0x6041:00 statusword         UINT16
    0x6064:00 position actual    INT32   encoder counts (increments)
    0x606C:00 velocity actual    INT32   velocity units (rig: rad/s per unit)
    0x6077:00 torque actual      INT16   per mille of rated torque
    0x603F:00 error code         UINT16  CiA 402 / drive error code, 0 = none
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

MODE_CST = 10  # 0x6060 value of Cyclic Synchronous Torque mode

RX_PDO_INDEX = 0x1600  # first RxPDO mapping object
TX_PDO_INDEX = 0x1A00  # first TxPDO mapping object
RX_ASSIGN_INDEX = 0x1C12  # SM2 (outputs) PDO assignment
TX_ASSIGN_INDEX = 0x1C13  # SM3 (inputs) PDO assignment

# (index, subindex, bit length) of each mapped object, in PDO order
RX_ENTRIES: tuple[tuple[int, int, int], ...] = (
    (0x6040, 0, 16), (0x6071, 0, 16), (0x60B2, 0, 16), (0x6060, 0, 8))
TX_ENTRIES: tuple[tuple[int, int, int], ...] = (
    (0x6041, 0, 16), (0x6064, 0, 32), (0x606C, 0, 32), (0x6077, 0, 16), (0x603F, 0, 16))

_RX = struct.Struct("<Hhhb")
_TX = struct.Struct("<HiihH")
RX_SIZE = _RX.size  # 7 bytes
TX_SIZE = _TX.size  # 14 bytes
# the cycle's own: no dataclass per exchange (controlword, torque, offset, mode) / the TxPDO fields
pack_rx_fields = _RX.pack
unpack_tx_fields = _TX.unpack_from
INT16_MIN, INT16_MAX = -0x8000, 0x7FFF


def mapping_entry(index: int, subindex: int, bits: int) -> int:
    """The UINT32 a PDO mapping object holds for one mapped object: index<<16 | sub<<8 | bits."""
    return (index << 16) | (subindex << 8) | bits


def entry_fields(entry: int) -> tuple[int, int, int]:
    """(index, subindex, bit length) of a UINT32 PDO mapping entry."""
    return entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF


RX_MAPPING = tuple(mapping_entry(*e) for e in RX_ENTRIES)
TX_MAPPING = tuple(mapping_entry(*e) for e in TX_ENTRIES)


@dataclass(frozen=True, slots=True)
class RxPdo:
    """Outputs of one drive, in drive units."""

    controlword: int
    target_torque_permille: int
    torque_offset_permille: int = 0
    mode: int = MODE_CST


@dataclass(frozen=True, slots=True)
class TxPdo:
    """Inputs of one drive, in drive units."""

    statusword: int
    position_counts: int
    velocity_units: int
    torque_permille: int
    error_code: int


def pack_rx(pdo: RxPdo) -> bytes:
    """The 7 bytes of RxPDO 0x1600."""
    return _RX.pack(pdo.controlword, pdo.target_torque_permille, pdo.torque_offset_permille, pdo.mode)


def unpack_rx(data: bytes) -> RxPdo:
    """RxPDO 0x1600 from its 7 bytes (the drive's side)."""
    return RxPdo(*_RX.unpack_from(data))


def pack_tx(pdo: TxPdo) -> bytes:
    """The 14 bytes of TxPDO 0x1A00 (the drive's side)."""
    return _TX.pack(pdo.statusword, pdo.position_counts, pdo.velocity_units,
                    pdo.torque_permille, pdo.error_code)


def unpack_tx(data: bytes) -> TxPdo:
    """TxPDO 0x1A00 from its 14 bytes."""
    return TxPdo(*_TX.unpack_from(data))


@dataclass(frozen=True, slots=True)
class Scaling:
    """Drive units <-> SI units of one axis.

    Attributes:
        counts_per_rev: encoder increments per revolution of the motor shaft (0x6064).
        rated_torque_nm: rated torque (0x6076); torques are in per mille of it.
        velocity_rad_s_per_unit: one unit of 0x606C in rad/s (rpm: 2*pi/60).
        direction: +1, or -1 when the drive counts against the bench's positive sense.
    """

    counts_per_rev: int
    rated_torque_nm: float
    velocity_rad_s_per_unit: float
    direction: int = 1

    def position_rad(self, counts: int) -> float:
        return self.direction * counts * (2.0 * math.pi / self.counts_per_rev)

    def position_counts(self, rad: float) -> int:
        return self.direction * math.floor(rad * self.counts_per_rev / (2.0 * math.pi))

    def velocity_rad_s(self, units: int) -> float:
        return self.direction * units * self.velocity_rad_s_per_unit

    def velocity_units(self, rad_s: float) -> int:
        return self.direction * round(rad_s / self.velocity_rad_s_per_unit)

    def torque_nm(self, permille: int) -> float:
        return self.direction * permille * self.rated_torque_nm / 1000.0

    def torque_permille(self, nm: float) -> int:
        """Nearest per-mille value, saturated to INT16."""
        value = round(self.direction * nm * 1000.0 / self.rated_torque_nm)
        return INT16_MAX if value > INT16_MAX else INT16_MIN if value < INT16_MIN else value


def mapping_object_ca(entries: tuple[int, ...]) -> bytes:
    """A PDO mapping object (0x16xx/0x1Axx) as one complete-access download from subindex 0:
    UINT8 count, a padding byte, then the UINT32 entries."""
    return struct.pack(f"<Bx{len(entries)}I", len(entries), *entries)


def assignment_object_ca(*pdo_indices: int) -> bytes:
    """A PDO assignment object (0x1C12/0x1C13) as one complete-access download from
    subindex 0: UINT8 count, a padding byte, then the UINT16 PDO indices."""
    return struct.pack(f"<Bx{len(pdo_indices)}H", len(pdo_indices), *pdo_indices)
