"""The SII EEPROM image of a virtual drive (ETG.1000.6 5.4, ETG.2010).

Words 0x00..0x3F hold the fixed part (identity at 0x08..0x0F, standard mailbox at
0x18..0x1C); categories follow from word 0x40, each a type word, a length word (in
words) and its data, ending with type 0xFFFF. SOEM reads the identity and mailbox words
directly and the categories through `ecx_siifind` (strings 10, general 30, FMMU 40,
SyncManager 41, PDO 50/51).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

CAT_STRINGS, CAT_GENERAL, CAT_FMMU, CAT_SM, CAT_TXPDO, CAT_RXPDO, CAT_END = 10, 30, 40, 41, 50, 51, 0xFFFF
MBX_PROTO_COE = 0x0004
COE_SDO, COE_SDO_INFO, COE_PDO_ASSIGN, COE_PDO_CONFIG, COE_SDO_CA = 0x01, 0x02, 0x04, 0x08, 0x20

# SyncManager control bytes (register 0x0804 + 8n): mode, direction, interrupts, watchdog
SM_MBX_WRITE = 0x26  # mailbox, master writes, ECAT/PDI interrupt
SM_MBX_READ = 0x22  # mailbox, master reads
SM_OUTPUTS = 0x64  # 3-buffer, master writes, PDI interrupt, watchdog trigger on
SM_INPUTS = 0x20  # 3-buffer, master reads


@dataclass(frozen=True, slots=True)
class MemoryLayout:
    """Physical addresses of the SyncManager buffers in the ESC's process RAM."""

    mbx_out: int = 0x1000  # SM0: master -> slave mailbox
    mbx_in: int = 0x1080  # SM1: slave -> master mailbox
    mbx_size: int = 128
    outputs: int = 0x1100  # SM2: RxPDO
    inputs: int = 0x1180  # SM3: TxPDO


def crc8(data: bytes) -> int:
    """The SII checksum of words 0..6 (CRC-8, polynomial 0x07, initial 0xFF)."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def _category(kind: int, data: bytes) -> bytes:
    if len(data) % 2:
        data += b"\x00"
    return struct.pack("<HH", kind, len(data) // 2) + data


def _strings(names: list[str]) -> bytes:
    out = bytes([len(names)])
    for name in names:
        raw = name.encode("ascii")
        out += bytes([len(raw)]) + raw
    return out


def _general(complete_access: bool) -> bytes:
    coe = COE_SDO | COE_SDO_INFO | COE_PDO_ASSIGN | COE_PDO_CONFIG | (COE_SDO_CA if complete_access else 0)
    # group, image, order, name string indices; reserved; CoE, FoE, EoE, SoE/ reserved
    # details; DS402 channels; SysmanClass; flags (bit 1 would block LRW); EBus current
    data = bytes([2, 0, 3, 1, 0, coe, 0, 0, 0, 0, 0, 0]) + struct.pack("<h", 0)
    return data + bytes(32 - len(data))


def _sm(layout: MemoryLayout, rx_size: int, tx_size: int) -> bytes:
    entries = [(layout.mbx_out, layout.mbx_size, SM_MBX_WRITE, 1), (layout.mbx_in, layout.mbx_size, SM_MBX_READ, 2),
               (layout.outputs, rx_size, SM_OUTPUTS, 3), (layout.inputs, tx_size, SM_INPUTS, 4)]
    # start, length, control, status (0), enable (bit 0), SM type (1 mbx out .. 4 inputs)
    return b"".join(struct.pack("<HHBBBB", start, size, ctrl, 0, 1, kind) for start, size, ctrl, kind in entries)


def build_image(vendor_id: int, product_code: int, revision: int, serial: int, name: str,
                rx_size: int, tx_size: int, complete_access: bool,
                layout: MemoryLayout = MemoryLayout()) -> bytes:
    """The EEPROM bytes of one drive (little-endian words)."""
    head = struct.pack("<7H", 0x0C80, 0x0000, 0x0000, 0x0000, 0x0000, 0x0000, 0x0000)  # PDI control .. alias, reserved
    head += struct.pack("<H", crc8(head))  # word 7: checksum of words 0..6
    head += struct.pack("<IIII", vendor_id, product_code, revision, serial)  # words 0x08..0x0F
    head += bytes(8)  # 0x10..0x13 execution delay, port delays, reserved
    head += struct.pack("<HHHH", 0, 0, 0, 0)  # 0x14..0x17 bootstrap mailbox: none
    head += struct.pack("<HHHHH", layout.mbx_out, layout.mbx_size, layout.mbx_in, layout.mbx_size, MBX_PROTO_COE)
    head += bytes(0x3E * 2 - len(head)) + struct.pack("<HH", 0x000F, 0x0001)  # size 2 kbyte, version 1
    body = _category(CAT_STRINGS, _strings([name, "Drives", "CST"]))
    body += _category(CAT_GENERAL, _general(complete_access))
    body += _category(CAT_FMMU, bytes([1, 2, 3, 0xFF]))  # FMMU0 outputs, FMMU1 inputs, FMMU2 mailbox state
    body += _category(CAT_SM, _sm(layout, rx_size, tx_size))
    image = head + body + struct.pack("<H", CAT_END)
    return image + b"\xff" * (2048 - len(image))
