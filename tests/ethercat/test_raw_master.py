"""A second, independent master (tests/ethercat/rawmaster.py, raw frames only) brings the
virtual drives up to OP and enables them by literal CiA 402 words: what a third-party
master on a bench with our virtual drives would do."""

from __future__ import annotations

import struct

import pytest

from tests.ethercat.rawmaster import APWR, BRD, BWR, LRW, RawMaster

pytestmark = pytest.mark.root
INIT, PREOP, SAFEOP, OP = 0x01, 0x02, 0x04, 0x08
STATIONS = (0x2001, 0x2002)
# CiA 402 CST: outputs controlword, target torque, torque offset, mode; inputs statusword,
# position, velocity, torque, error code (7 and 14 bytes per drive)
RX_ENTRIES = (0x60400010, 0x60710010, 0x60B20010, 0x60600008)
TX_ENTRIES = (0x60410010, 0x60640020, 0x606C0020, 0x60770010, 0x603F0010)


@pytest.fixture
def master(veth_pair, rig_on_pair, start_drives):  # noqa: ANN001, ANN201
    drives = start_drives(rig_on_pair())
    raw = RawMaster(veth_pair[0])
    yield raw, drives
    raw.close()


def _map_cst(raw: RawMaster, station: int) -> None:
    """CiA 301's order, entry by entry (no complete access)."""
    for assign, mapping, entries in ((0x1C12, 0x1600, RX_ENTRIES), (0x1C13, 0x1A00, TX_ENTRIES)):
        raw.sdo_download(station, assign, 0, b"\x00")
        raw.sdo_download(station, mapping, 0, b"\x00")
        for sub, entry in enumerate(entries, start=1):
            raw.sdo_download(station, mapping, sub, struct.pack("<I", entry))
        raw.sdo_download(station, mapping, 0, bytes([len(entries)]))
        raw.sdo_download(station, assign, 1, struct.pack("<H", mapping))
        raw.sdo_download(station, assign, 0, b"\x01")


def _process_data(raw: RawMaster, position: int, station: int) -> None:
    # SM2 outputs at 0x1100 (7 bytes, 3-buffer, master writes, watchdog), SM3 inputs at 0x1180
    raw.write(station, 0x0810, struct.pack("<HHBBBB", 0x1100, 7, 0x64, 0, 1, 0))
    raw.write(station, 0x0818, struct.pack("<HHBBBB", 0x1180, 14, 0x20, 0, 1, 0))
    # FMMU0 writes logical 7p.. to SM2, FMMU1 reads SM3 to logical 14 + 14p..
    raw.write(station, 0x0600, struct.pack("<IHBBHBBBxxx", 7 * position, 7, 0, 7, 0x1100, 0, 2, 1))
    raw.write(station, 0x0610, struct.pack("<IHBBHBBBxxx", 14 + 14 * position, 14, 0, 7, 0x1180, 0, 1, 1))


def _exchange(raw: RawMaster, controlword: int, torque_permille: int) -> list[tuple[int, ...]]:
    outputs = struct.pack("<Hhhb", controlword, torque_permille, 0, 10) * 2
    data, wkc = raw.datagram(LRW, 0, 0, outputs + bytes(28))
    assert wkc == 6  # per drive: 2 for the write FMMU, 1 for the read FMMU
    return [struct.unpack_from("<HiihH", data, 14 + 14 * n) for n in range(2)]


def test_an_independent_master_brings_the_drives_to_op_and_enables_them(master) -> None:  # noqa: ANN001
    raw, drives = master
    _, count = raw.datagram(BRD, 0, 0x0000, b"\x00\x00")
    assert count == 2
    raw.datagram(BWR, 0, 0x0120, struct.pack("<H", INIT | 0x10))  # INIT, acknowledge errors
    raw.datagram(BWR, 0, 0x0600, bytes(0x100))  # FMMUs off
    raw.datagram(BWR, 0, 0x0800, bytes(0x80))  # SyncManagers off
    for position, station in enumerate(STATIONS):
        _, wkc = raw.datagram(APWR, -position, 0x0010, struct.pack("<H", station))
        assert wkc == 1
    identities = [struct.unpack("<II", raw.sii_words(s, 0x08, 4)) for s in STATIONS]
    assert identities == [(0x000000FB, 0x61500000)] * 2
    assert [struct.unpack("<HHHH", raw.sii_words(s, 0x18, 4)) for s in STATIONS] == [(0x1000, 128, 0x1080, 128)] * 2
    names = [raw.sii_name(s) for s in STATIONS]
    assert len(set(names)) == 2, names  # each slave its own name
    for station in STATIONS:
        raw.write(station, 0x0800, struct.pack("<HHBBBB", 0x1000, 128, 0x26, 0, 1, 0))  # SM0 mailbox out
        raw.write(station, 0x0808, struct.pack("<HHBBBB", 0x1080, 128, 0x22, 0, 1, 0))  # SM1 mailbox in
        assert raw.request_state(station, PREOP) == PREOP
        assert raw.sdo_upload(station, 0x1000, 0) == struct.pack("<I", 0x00020192)  # CiA 402 servo drive
        objects = raw.od_list(station)  # SDO Information, as a configuration tool walks it
        assert {0x6040, 0x6041, 0x6071, 0x6077, 0x1C12, 0x1A00} <= set(objects)
        assert raw.object_name(station, 0x6040) == "Controlword"
        _map_cst(raw, station)
        assert raw.sdo_upload(station, 0x1A00, 2) == struct.pack("<I", 0x60640020)
    for position, station in enumerate(STATIONS):
        _process_data(raw, position, station)
        raw.write(station, 0x0420, struct.pack("<H", 10000))  # SM watchdog: 10000 x 100 µs = 1 s
        assert raw.request_state(station, SAFEOP) == SAFEOP
    _exchange(raw, 0x0006, 0)  # valid outputs before OP
    for station in STATIONS:
        raw.write(station, 0x0120, struct.pack("<H", OP))
    _exchange(raw, 0x0006, 0)
    assert [struct.unpack("<H", raw.read(s, 0x0130, 2))[0] for s in STATIONS] == [OP, OP]
    statuswords = [[tx[0] for tx in _exchange(raw, word, 0)] for word in (0x0006, 0x0007, 0x000F)]
    assert statuswords == [[0x0221] * 2, [0x0233] * 2, [0x0237] * 2]  # ready, switched on, enabled (+ remote)
    inputs = _exchange(raw, 0x000F, 100)
    assert [d["torque_command_nm"] for d in drives.request("status")["drives"]] == pytest.approx([0.017] * 2)
    assert all(tx[4] == 0 for tx in inputs)  # no error code
    for station in STATIONS:
        raw.write(station, 0x0120, struct.pack("<H", INIT))
    assert [d["al_state"] for d in drives.request("status")["drives"]] == ["INIT", "INIT"]
