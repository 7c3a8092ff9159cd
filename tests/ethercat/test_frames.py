"""EtherCAT frames byte for byte, and the addressing and working-counter rules of the line."""

from __future__ import annotations

import struct

import pytest

from runtime.config.load import load_rig
from runtime.virtual import frames as f
from runtime.virtual.drive import DriveIdentity, VirtualDrive
from runtime.virtual.esc import PREOP
from runtime.virtual.line import Line

VIRTUAL_RIG = "ethercat-virtual"


def datagram(cmd: int, adp: int, ado: int, data: bytes, idx: int = 0x11) -> f.Datagram:
    return f.Datagram(cmd, idx, adp, ado, bytearray(data))


def test_payload_bytes() -> None:
    # one BRD of 2 bytes at 0x0000 (SOEM's slave count), as ecx_BRD builds it
    payload = f.build_payload([datagram(f.BRD, 0x0000, 0x0000, b"\x00\x00", idx=0x05)])
    assert payload == bytes([0x0E, 0x10, 0x07, 0x05, 0, 0, 0, 0, 0x02, 0x00, 0, 0, 0, 0, 0, 0])
    (d,) = f.parse_datagrams(payload)
    assert (d.cmd, d.idx, bytes(d.data), d.wkc) == (f.BRD, 5, b"\x00\x00", 0)


def test_two_datagrams_and_more_flag() -> None:
    payload = f.build_payload([datagram(f.FPRD, 0x1001, 0x0130, b"\x00\x00"), datagram(f.LRW, 0, 0, bytes(3))])
    first_flags = struct.unpack_from("<H", payload, 2 + 6)[0]
    assert first_flags == 0x8002  # length 2, more datagrams follow
    assert [d.cmd for d in f.parse_datagrams(payload)] == [f.FPRD, f.LRW]


@pytest.mark.parametrize("bad", [b"", b"\x0e\x20" + bytes(14), b"\xff\x17" + bytes(14)])
def test_malformed_frames_are_refused(bad: bytes) -> None:
    with pytest.raises(f.FrameError):
        f.parse_datagrams(bad)


def test_reply_sets_the_locally_administered_bit() -> None:
    request = bytes([0xFF] * 6) + bytes([0x01] * 6) + b"\x88\xa4"
    assert f.reply_ethernet_header(request) == bytes([0xFF] * 6) + bytes([0x03] + [0x01] * 5) + b"\x88\xa4"


@pytest.fixture
def line() -> Line:
    rig, _, _ = load_rig(VIRTUAL_RIG)
    drives = [VirtualDrive(DriveIdentity(f"d{n}", 0xFB, 0x1234, 1, n, 20000, 0.17, 1e-4))
              for n in range(3)]
    return Line(drives, rig.plant, rig.period_s)


def run(line: Line, *datagrams: f.Datagram) -> list[f.Datagram]:
    return f.parse_datagrams(line.process(f.build_payload(list(datagrams)), now_s=0.0))


def test_broadcast_read_counts_every_slave_and_or_merges(line: Line) -> None:
    line.drives[1].esc.mem[0x0F80] = 0x0C
    line.drives[2].esc.mem[0x0F80] = 0x30
    (d,) = run(line, datagram(f.BRD, 0, 0x0F80, b"\x01"))
    assert d.wkc == 3 and d.data == bytearray([0x3D]) and d.adp == 3


def test_auto_increment_addresses_one_slave_by_position(line: Line) -> None:
    (w,) = run(line, datagram(f.APWR, 0xFFFF, 0x0010, struct.pack("<H", 0x1002)))  # position 2
    assert w.wkc == 1 and w.adp == 2
    assert [d.esc.station_address for d in line.drives] == [0, 0x1002, 0]
    (r,) = run(line, datagram(f.FPRD, 0x1002, 0x0010, b"\x00\x00"))
    assert r.wkc == 1 and r.data == bytearray(struct.pack("<H", 0x1002))
    (miss,) = run(line, datagram(f.FPRD, 0x1009, 0x0010, b"\x00\x00"))
    assert miss.wkc == 0


def test_read_write_counts_three_and_returns_the_old_value(line: Line) -> None:
    run(line, datagram(f.APWR, 0, 0x0010, struct.pack("<H", 0x1001)))
    (d,) = run(line, datagram(f.FPRW, 0x1001, 0x0F00, b"\xAA"))
    assert d.wkc == 3 and d.data == bytearray(b"\x00") and line.drives[0].esc.mem[0x0F00] == 0xAA


def test_read_only_registers_keep_their_value(line: Line) -> None:
    (d,) = run(line, datagram(f.BWR, 0, 0x0000, b"\x00\x00"))
    assert d.wkc == 3 and line.drives[0].esc.mem[0x0000] == 0x11


def test_armw_one_slave_reads_the_others_write(line: Line) -> None:
    line.drives[0].esc.mem[0x0F10:0x0F14] = b"\x01\x02\x03\x04"
    (d,) = run(line, datagram(f.ARMW, 0, 0x0F10, bytes(4)))
    assert d.data == bytearray(b"\x01\x02\x03\x04") and d.wkc == 3
    assert bytes(line.drives[2].esc.mem[0x0F10:0x0F14]) == b"\x01\x02\x03\x04"


def test_logical_read_write_counts_one_per_read_and_two_per_write_fmmu(line: Line) -> None:
    esc = line.drives[0].esc
    struct.pack_into("<IHBBHBBB", esc.mem, 0x0600, 0x100, 2, 0, 7, 0x1100, 0, 2, 1)  # write FMMU
    struct.pack_into("<IHBBHBBB", esc.mem, 0x0610, 0x102, 2, 0, 7, 0x1180, 0, 1, 1)  # read FMMU
    esc.mem[0x1180:0x1182] = b"\x55\x66"
    (d,) = run(line, datagram(f.LRW, 0x0100, 0x0000, b"\x11\x22\x00\x00"))
    assert d.wkc == 3 and d.data == bytearray(b"\x11\x22\x55\x66")
    assert bytes(esc.mem[0x1100:0x1102]) == b"\x11\x22"
    (r,) = run(line, datagram(f.LRD, 0x0100, 0x0000, bytes(4)))
    assert r.wkc == 1  # an LRD does not count the write FMMU


def test_mailbox_read_of_an_empty_sm1_is_not_counted(line: Line) -> None:
    esc = line.drives[0].esc
    struct.pack_into("<HHBBBB", esc.mem, 0x0808, 0x1080, 128, 0x22, 0, 1, 0)
    struct.pack_into("<H", esc.mem, 0x0130, PREOP)
    (d,) = run(line, datagram(f.APRD, 0, 0x1080, bytes(128)))
    assert d.wkc == 0


def test_injected_faults(line: Line) -> None:
    line.faults.drop_frames = 1
    assert line.process(f.build_payload([datagram(f.BRD, 0, 0, b"\x00")]), 0.0) is None
    line.faults.zero_wkc_frames = 1
    (d,) = run(line, datagram(f.BRD, 0, 0, b"\x00"))
    assert d.wkc == 0
    (d,) = run(line, datagram(f.BRD, 0, 0, b"\x00"))
    assert d.wkc == 3
    line.faults.corrupt_frames = 1
    (d,) = run(line, datagram(f.BRD, 0, 0, b"\x00", idx=0x21))
    assert d.idx == 0xDE and d.wkc == 3  # served, but no longer the master's index 0x21
