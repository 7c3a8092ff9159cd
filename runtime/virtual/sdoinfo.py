"""SDO Information (ETG.1000.6 5.6.3) for a virtual drive: what a configuration tool or a
third-party master uses to walk the object dictionary.

Mailbox data: CoE header UINT16 (service 8 << 12), then the SDO Information header
(opcode UINT8 with bit 7 "incomplete", reserved UINT8, fragments left UINT16) and:

    0x01 get OD list request     list type UINT16 (0 counts, 1 all, 2 RxPDO-, 3 TxPDO-mappable)
    0x02 ... response            list type UINT16, then the indices (UINT16 each)
    0x03 get object description  index UINT16
    0x04 ... response            index, data type UINT16, max subindex UINT8, object code UINT8, name
    0x05 get entry description   index UINT16, subindex UINT8, value info UINT8
    0x06 ... response            index, subindex, value info, data type UINT16, bit length UINT16,
                                 object access UINT16, name
    0x07 SDO Information error   abort code UINT32

Every answer here fits one mailbox (the dictionary is small), so fragments left is 0.
"""

from __future__ import annotations

import struct

from runtime.virtual.coe import ABORT_NO_OBJECT, COE_SDO_INFO, MBX_HEADER, OBJECT_NAMES, Entry, \
    ObjectDictionary, SdoAbort

OD_LIST_REQ, OD_LIST_RES, OBJECT_REQ, OBJECT_RES, ENTRY_REQ, ENTRY_RES, INFO_ERROR = 1, 2, 3, 4, 5, 6, 7
LIST_COUNTS, LIST_ALL, LIST_RX_MAPPABLE, LIST_TX_MAPPABLE = 0, 1, 2, 3
OBJECT_VAR, OBJECT_ARRAY = 7, 8
DATA_TYPES = {"b": 0x0002, "h": 0x0003, "i": 0x0004, "B": 0x0005, "H": 0x0006, "I": 0x0007}  # CiA 301 table 44
# object access (ETG.1000.6 table 40): read in PRE-OP/SAFE-OP/OP, write in PRE-OP/SAFE-OP/OP,
# RxPDO mappable (bit 6), TxPDO mappable (bit 7)
READ_ALL, WRITE_ALL, RX_MAPPABLE, TX_MAPPABLE = 0x0007, 0x0038, 0x0040, 0x0080


def access_word(entry: Entry, pdo_object: bool) -> int:
    """Who may read and write the entry when; PDO objects are written in PRE-OP only."""
    access = READ_ALL
    if entry.writable:
        access |= 0x0008 if pdo_object else WRITE_ALL
    if entry.mappable:
        access |= RX_MAPPABLE if entry.writable else TX_MAPPABLE
    return access


def _header(opcode: int) -> bytes:
    return struct.pack("<HBBH", COE_SDO_INFO << 12, opcode, 0, 0)


def _od_list(od: ObjectDictionary, list_type: int) -> bytes:
    indices = sorted(od.objects)
    rx = [i for i in indices if od.objects[i][0].mappable and od.objects[i][0].writable]
    tx = [i for i in indices if od.objects[i][0].mappable and not od.objects[i][0].writable]
    if list_type == LIST_COUNTS:
        return struct.pack("<H5H", list_type, len(indices), len(rx), len(tx), 0, 0)
    chosen = {LIST_ALL: indices, LIST_RX_MAPPABLE: rx, LIST_TX_MAPPABLE: tx}.get(list_type, [])
    return struct.pack(f"<H{len(chosen)}H", list_type, *chosen)


def _object(od: ObjectDictionary, index: int) -> bytes:
    obj = od.objects.get(index)
    if obj is None:
        raise SdoAbort(ABORT_NO_OBJECT)
    kind = OBJECT_VAR if len(obj) == 1 else OBJECT_ARRAY
    max_sub = 0 if kind == OBJECT_VAR else len(obj) - 1
    data_type = DATA_TYPES[obj[0].fmt if kind == OBJECT_VAR else obj[1].fmt]
    return struct.pack("<HHBB", index, data_type, max_sub, kind) + OBJECT_NAMES[index].encode("ascii")


def _entry(od: ObjectDictionary, index: int, subindex: int, value_info: int) -> bytes:
    entry = od.entry(index, subindex)
    pdo_object = index in (0x1C12, 0x1C13) or 0x1600 <= index < 0x1C00
    return (struct.pack("<HBBHHH", index, subindex, value_info & 0x07, DATA_TYPES[entry.fmt], entry.size * 8,
                        access_word(entry, pdo_object)) + entry.name.encode("ascii"))


def is_request(mailbox: bytes) -> bool:
    """Whether a mailbox holds an SDO Information request (CoE, service 8)."""
    return mailbox[5] & 0x0F == 0x03 and mailbox[MBX_HEADER + 1] >> 4 == COE_SDO_INFO


def answer(od: ObjectDictionary, mailbox: bytes) -> bytes:
    """The mailbox data (CoE header on) answering one SDO Information request."""
    opcode = mailbox[MBX_HEADER + 2] & 0x7F
    data = mailbox[MBX_HEADER + 6:]
    try:
        if opcode == OD_LIST_REQ:
            return _header(OD_LIST_RES) + _od_list(od, struct.unpack_from("<H", data)[0])
        if opcode == OBJECT_REQ:
            return _header(OBJECT_RES) + _object(od, struct.unpack_from("<H", data)[0])
        if opcode == ENTRY_REQ:
            index, subindex, value_info = struct.unpack_from("<HBB", data)
            return _header(ENTRY_RES) + _entry(od, index, subindex, value_info)
    except SdoAbort as abort:
        return _header(INFO_ERROR) + struct.pack("<I", abort.code)
    return _header(INFO_ERROR) + struct.pack("<I", 0x05040001)  # command specifier not valid

