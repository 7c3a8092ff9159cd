"""Byte-exact SDO frames of the virtual drives' CoE server, as SOEM sends and reads them."""

from __future__ import annotations

import struct

import pytest

from runtime.backends import pdo
from runtime.virtual import coe


def server() -> coe.SdoServer:
    return coe.SdoServer(coe.ObjectDictionary(0xFB, 0x1234, 0x10000, 7, rated_torque_mnm=170))


def request(command: int, index: int, subindex: int, data: bytes = bytes(4), counter: int = 1) -> bytes:
    """A CoE SDO request mailbox, padded to the 128-byte SM0 buffer as SOEM writes it."""
    body = struct.pack("<HBHB", 0x2000, command, index, subindex) + data
    return (struct.pack("<HHBB", len(body), 0, 0, 0x03 | counter << 4) + body).ljust(128, b"\x00")


def test_expedited_upload_of_one_byte() -> None:
    # SOEM ecx_SDOread(0x1C00, 0): command 0x40; the answer is expedited, 1 byte (n = 3)
    reply = server().handle(request(0x40, 0x1C00, 0x00), pdo_config_allowed=True)
    assert reply == bytes([0x0A, 0x00, 0x00, 0x00, 0x00, 0x13,  # mailbox: 10 bytes, CoE, counter 1
                           0x00, 0x30,  # CoE: SDO response
                           0x4F, 0x00, 0x1C, 0x00,  # expedited, size indicated, 3 bytes unused
                           0x04, 0x00, 0x00, 0x00])


def test_expedited_upload_sizes_match_the_object() -> None:
    s = server()
    reply = s.handle(request(0x40, 0x1018, 0x02), True)
    assert reply[8] == 0x43 and reply[12:16] == struct.pack("<I", 0x1234)  # UINT32: n = 0
    reply = s.handle(request(0x40, 0x1C12, 0x01), True)
    assert reply[8] == 0x4B and reply[12:14] == struct.pack("<H", 0x1600)  # UINT16: n = 2


def test_complete_access_upload_pads_subindex_0() -> None:
    # ecx_readPDOmapCA: 0x1C00 with CA (0x50) -> normal response: count, pad, SM types 1..4
    reply = server().handle(request(0x50, 0x1C00, 0x00), True)
    assert reply == bytes([0x10, 0x00, 0x00, 0x00, 0x00, 0x13, 0x00, 0x30,
                           0x41, 0x00, 0x1C, 0x00, 0x06, 0x00, 0x00, 0x00,
                           0x04, 0x00, 0x01, 0x02, 0x03, 0x04])


def test_expedited_download_and_its_response() -> None:
    s = server()
    # ecx_SDOwrite(0x1C12, 0, 1 byte): command 0x23 | (4 - 1) << 2 = 0x2F
    reply = s.handle(request(0x2F, 0x1C12, 0x00, b"\x00\x00\x00\x00"), True)
    assert reply == bytes([0x0A, 0x00, 0x00, 0x00, 0x00, 0x13, 0x00, 0x30,
                           0x60, 0x12, 0x1C, 0x00, 0x00, 0x00, 0x00, 0x00])
    assert s.od.objects[0x1C12][0].value == 0


def test_cst_mapping_without_complete_access() -> None:
    s = server()
    writes = [(0x1C12, 0, b"\x00"), (0x1600, 0, b"\x00")]
    writes += [(0x1600, n, struct.pack("<I", e)) for n, e in enumerate(pdo.RX_MAPPING, start=1)]
    writes += [(0x1600, 0, b"\x04"), (0x1C12, 1, struct.pack("<H", 0x1600)), (0x1C12, 0, b"\x01")]
    for index, sub, data in writes:
        command = 0x23 | (4 - len(data)) << 2
        reply = s.handle(request(command, index, sub, data.ljust(4, b"\x00")), True)
        assert reply[8] == 0x60, f"0x{index:04X}:{sub} refused: {reply.hex()}"
    assert s.od.pdo_size(pdo.RX_ASSIGN_INDEX) == pdo.RX_SIZE


def test_cst_mapping_with_complete_access() -> None:
    s = server()
    data = pdo.mapping_object_ca(pdo.TX_MAPPING)  # 22 bytes: normal download, CA (0x31)
    reply = s.handle(request(0x31, 0x1A00, 0x00, struct.pack("<I", len(data)) + data), True)
    assert reply[8] == 0x60
    assert s.od.pdo_size(pdo.TX_ASSIGN_INDEX) == pdo.TX_SIZE


def test_segmented_download() -> None:
    s = server()
    data = pdo.mapping_object_ca(pdo.TX_MAPPING)
    first = s.handle(request(0x31, 0x1A00, 0x00, struct.pack("<I", len(data)) + data[:8]), True)
    assert first[8] == 0x60
    # one more segment with the remaining 14 bytes (toggle 0, last), as ecx_SDOwrite sends it
    body = struct.pack("<HB", 0x2000, 0x01) + data[8:]
    segment = (struct.pack("<HHBB", len(body), 0, 0, 0x23) + body).ljust(128, b"\x00")
    reply = s.handle(segment, True)
    assert reply[8] == 0x20  # download segment response, toggle 0
    assert s.od.pdo_size(pdo.TX_ASSIGN_INDEX) == pdo.TX_SIZE


@pytest.mark.parametrize(("command", "index", "sub", "data", "abort"), [
    (0x40, 0x2000, 0, bytes(4), coe.ABORT_NO_OBJECT),
    (0x40, 0x1018, 9, bytes(4), coe.ABORT_NO_SUBINDEX),
    (0x2B, 0x1018, 1, bytes(4), coe.ABORT_READ_ONLY),
    (0x2B, 0x1600, 1, bytes(4), coe.ABORT_LENGTH),  # 2 bytes into a UINT32
    (0x23, 0x1600, 1, bytes(4), coe.ABORT_SUB0_NOT_ZERO),  # entries change while sub 0 is 2
    (0x2F, 0x1600, 0, b"\x09\x00\x00\x00", coe.ABORT_VALUE_RANGE),
    (0x2B, 0x1C12, 1, b"\x00\x1A\x00\x00", coe.ABORT_SUB0_NOT_ZERO),
])
def test_aborts(command: int, index: int, sub: int, data: bytes, abort: int) -> None:
    reply = server().handle(request(command, index, sub, data), True)
    assert reply[8] == 0x80 and struct.unpack_from("<I", reply, 12)[0] == abort


def test_unmappable_object_and_state_are_refused() -> None:
    s = server()
    s.handle(request(0x2F, 0x1600, 0, bytes(4)), True)
    s.handle(request(0x23, 0x1600, 1, struct.pack("<I", 0x10000020)), True)  # device type: not mappable
    reply = s.handle(request(0x2F, 0x1600, 0, b"\x01\x00\x00\x00"), True)
    assert struct.unpack_from("<I", reply, 12)[0] == coe.ABORT_NOT_MAPPABLE
    reply = s.handle(request(0x2F, 0x1C12, 0, bytes(4)), pdo_config_allowed=False)  # not PRE-OP
    assert struct.unpack_from("<I", reply, 12)[0] == coe.ABORT_STATE


def test_mailbox_counter_cycles_1_to_7() -> None:
    s = server()
    counters = [s.handle(request(0x40, 0x1000, 0), True)[5] >> 4 for _ in range(9)]
    assert counters == [1, 2, 3, 4, 5, 6, 7, 1, 2]


def test_other_mailbox_protocols_get_a_mailbox_error() -> None:
    raw = struct.pack("<HHBB", 4, 0, 0, 0x04) + bytes(4)  # FoE
    assert server().handle(raw.ljust(128, b"\x00"), True)[5] & 0x0F == 0x00


def info_request(opcode: int, data: bytes, counter: int = 1) -> bytes:
    """An SDO Information request (CoE service 8), as ecx_readODlist / ecx_readODdescription send it."""
    body = struct.pack("<HBBH", 0x8000, opcode, 0, 0) + data
    return (struct.pack("<HHBB", len(body), 0, 0, 0x03 | counter << 4) + body).ljust(128, b"\x00")


def test_sdo_information_od_list_and_object_description_bytes() -> None:
    from runtime.virtual import sdoinfo

    od = server().od
    reply = sdoinfo.answer(od, info_request(0x01, struct.pack("<H", 0x0001)))  # all objects
    assert reply[:8] == bytes([0x00, 0x80, 0x02, 0x00, 0x00, 0x00, 0x01, 0x00])  # service 8, OD list response
    indices = struct.unpack_from(f"<{(len(reply) - 8) // 2}H", reply, 8)
    assert indices == tuple(sorted(od.objects)) and 0x6040 in indices
    reply = sdoinfo.answer(od, info_request(0x03, struct.pack("<H", 0x6040)))
    assert reply == bytes([0x00, 0x80, 0x04, 0x00, 0x00, 0x00,  # object description response
                           0x40, 0x60, 0x06, 0x00, 0x00, 0x07]) + b"Controlword"  # UINT16, max sub 0, VAR
    reply = sdoinfo.answer(od, info_request(0x05, struct.pack("<HBB", 0x1A00, 1, 0x07)))
    assert reply == bytes([0x00, 0x80, 0x06, 0x00, 0x00, 0x00, 0x00, 0x1A, 0x01, 0x07,  # entry description
                           0x07, 0x00, 0x20, 0x00, 0x0F, 0x00]) + b"SubIndex 001"  # UINT32, 32 bits, rw in PRE-OP
    reply = sdoinfo.answer(od, info_request(0x03, struct.pack("<H", 0x2000)))
    assert reply == bytes([0x00, 0x80, 0x07, 0x00, 0x00, 0x00]) + struct.pack("<I", coe.ABORT_NO_OBJECT)
