"""The virtual drive's side of the process data, byte for byte, from the standard's layout
(CiA 402 CST objects, CiA 301 mapping entries), apart from the master's `pdo` module:
the RxPDO bytes a master writes into SM2, and the TxPDO bytes the drive puts into SM3."""

from __future__ import annotations

import math
import struct

import pytest

from runtime.virtual import esc as e
from runtime.virtual import statemachine as sm
from runtime.virtual.drive import DriveIdentity, VirtualDrive

RX_ENTRIES = (0x60400010, 0x60710010, 0x60B20010, 0x60600008)
TX_ENTRIES = (0x60410010, 0x60640020, 0x606C0020, 0x60770010, 0x603F0010)


@pytest.fixture
def drive() -> VirtualDrive:
    # 20000 counts per revolution, rated 0.17 N*m, velocity in 0.001 rpm
    d = VirtualDrive(DriveIdentity("d", 0xFB, 0x1234, 0x10000, 1, 20000, 0.17, 2 * math.pi / 60e3))
    for index, entries in ((0x1600, RX_ENTRIES), (0x1A00, TX_ENTRIES)):  # as an SDO download leaves them
        obj = d.od.objects[index]
        for sub, entry in enumerate(entries, start=1):
            obj[sub].value = entry
        obj[0].value = len(entries)
    d.od.mapping_version += 1
    esc = d.esc
    esc.write(e.SM_BASE + 16, struct.pack("<HHBBBB", 0x1100, 7, 0x64, 0, 1, 0), 0.0)
    esc.write(e.SM_BASE + 24, struct.pack("<HHBBBB", 0x1180, 14, 0x20, 0, 1, 0), 0.0)
    struct.pack_into("<H", esc.mem, e.AL_STATUS, e.OP)
    return d


def cycle(drive: VirtualDrive, outputs: bytes, position_rad: float = 0.0, velocity_rad_s: float = 0.0,
          torque_nm: float = 0.0) -> bytes:
    drive.esc.mem[0x1100:0x1107] = outputs
    drive.take_outputs()
    drive.give_inputs(position_rad, velocity_rad_s, torque_nm)
    return bytes(drive.esc.mem[0x1180:0x118E])


def test_enable_and_torque_from_literal_outputs(drive: VirtualDrive) -> None:
    # controlword, target torque (per mille), torque offset, mode 10
    assert cycle(drive, bytes([0x06, 0x00, 0x00, 0x00, 0x00, 0x00, 0x0A]))[:2] == bytes([0x21, 0x02])
    assert cycle(drive, bytes([0x07, 0x00, 0x00, 0x00, 0x00, 0x00, 0x0A]))[:2] == bytes([0x33, 0x02])
    assert cycle(drive, bytes([0x0F, 0x00, 0x00, 0x00, 0x00, 0x00, 0x0A]))[:2] == bytes([0x37, 0x02])
    cycle(drive, bytes([0x0F, 0x00, 0xF4, 0x01, 0xF6, 0xFF, 0x0A]))  # 500 - 10 per mille
    assert drive.torque_command_nm == pytest.approx(0.49 * 0.17)
    cycle(drive, bytes([0x0F, 0x00, 0xF4, 0x01, 0x00, 0x00, 0x09]))  # mode 9 (CSV): no torque in CST only
    assert drive.torque_command_nm == 0.0


def test_literal_inputs(drive: VirtualDrive) -> None:
    for word in (0x06, 0x07, 0x0F):
        cycle(drive, bytes([word, 0, 0, 0, 0, 0, 0x0A]))
    # half a revolution = 10000 counts; 1 rev/s = 60 rpm = 60000 units; 0.085 N*m = 500 per mille
    inputs = cycle(drive, bytes([0x0F, 0, 0, 0, 0, 0, 0x0A]), math.pi, 2 * math.pi, 0.085)
    assert inputs == bytes([0x37, 0x02, 0x10, 0x27, 0x00, 0x00, 0x60, 0xEA, 0x00, 0x00, 0xF4, 0x01, 0x00, 0x00])
    inputs = cycle(drive, bytes([0x0F, 0, 0, 0, 0, 0, 0x0A]), -1e-9, 0.0, -0.17)
    assert inputs[2:6] == b"\xff\xff\xff\xff" and inputs[10:12] == struct.pack("<h", -1000)  # floor: -1 count


def test_fault_shows_its_code_in_the_inputs(drive: VirtualDrive) -> None:
    drive.raise_fault(0x2310)
    inputs = cycle(drive, bytes([0x0F, 0, 0, 0, 0, 0, 0x0A]))
    assert inputs[:2] == bytes([0x08, 0x02]) and inputs[12:14] == bytes([0x10, 0x23])
    inputs = cycle(drive, bytes([0x80, 0, 0, 0, 0, 0, 0x0A]))  # rising edge of bit 7
    assert inputs[:2] == bytes([0x40, 0x02]) and inputs[12:14] == bytes([0x00, 0x00])
    assert drive.state == sm.SWITCH_ON_DISABLED


def test_a_different_mapping_is_compiled_again(drive: VirtualDrive) -> None:
    obj = drive.od.objects[0x1A00]  # a third-party master maps only the statusword and position
    obj[0].value, obj[1].value, obj[2].value = 2, 0x60410010, 0x60640020
    drive.od.mapping_version += 1
    inputs = cycle(drive, bytes([0x06, 0, 0, 0, 0, 0, 0x0A]), math.pi)
    assert inputs[:6] == bytes([0x21, 0x02, 0x10, 0x27, 0x00, 0x00])


def test_an_rx_mapping_in_another_order_is_read_by_its_entries(drive: VirtualDrive) -> None:
    obj = drive.od.objects[0x1600]  # mode first, then controlword and target torque; no offset
    obj[0].value, obj[1].value, obj[2].value, obj[3].value = 3, 0x60600008, 0x60400010, 0x60710010
    drive.od.mapping_version += 1
    for word in (0x06, 0x07, 0x0F):
        cycle(drive, bytes([0x0A, word, 0x00, 0x00, 0x00, 0, 0]))
    assert drive.state == sm.OPERATION_ENABLED
    cycle(drive, bytes([0x0A, 0x0F, 0x00, 0xF4, 0x01, 0, 0]))  # 500 per mille
    assert drive.torque_command_nm == pytest.approx(0.5 * 0.17)


def sdo(drive: VirtualDrive, command: int, index: int, data: bytes = bytes(4)) -> bytes:
    """One SDO request of subindex 0 through the drive's mailbox, as SOEM pads it; the reply's
    4 data bytes."""
    body = struct.pack("<HBHB", 0x2000, command, index, 0) + data
    reply = drive.mailbox((struct.pack("<HHBB", len(body), 0, 0, 0x03 | 1 << 4) + body).ljust(128, b"\x00"), e.OP)
    assert reply[9:12] == struct.pack("<HB", index, 0) and reply[8] & 0xE0 != 0x80, reply.hex()  # not an abort
    return reply[12:16]


def test_sdo_uploads_of_mapped_objects_see_the_last_cycle(drive: VirtualDrive) -> None:
    """The cycle keeps the CST objects' values in the tuples of its struct calls and puts them
    into the object dictionary only when something reads it (`_entries_from_cycle`): an SDO
    upload sees each mapped object as of the last cycle, and an SDO download until the next."""
    for word in (0x06, 0x07, 0x0F):
        cycle(drive, bytes([word, 0, 0, 0, 0, 0, 0x0A]))
    cycle(drive, bytes([0x0F, 0x00, 0xF4, 0x01, 0xF6, 0xFF, 0x0A]), math.pi, 2 * math.pi, 0.085)
    assert sdo(drive, 0x40, 0x6040)[:2] == bytes([0x0F, 0x00])  # controlword
    assert sdo(drive, 0x40, 0x6071)[:2] == struct.pack("<h", 500)  # target torque
    assert sdo(drive, 0x40, 0x60B2)[:2] == struct.pack("<h", -10)  # torque offset
    assert sdo(drive, 0x40, 0x6061)[:1] == bytes([0x0A])  # modes of operation display
    assert sdo(drive, 0x40, 0x6041)[:2] == bytes([0x37, 0x02])  # statusword: operation enabled, remote
    assert sdo(drive, 0x40, 0x6064) == struct.pack("<i", 10000)  # half a revolution
    assert sdo(drive, 0x40, 0x6077)[:2] == struct.pack("<h", 500)  # 0.085 of 0.17 N*m
    sdo(drive, 0x2B, 0x6071, struct.pack("<hxx", 123))  # a download holds until the next cycle
    assert sdo(drive, 0x40, 0x6071)[:2] == struct.pack("<h", 123)
    cycle(drive, bytes([0x0F, 0x00, 0x2C, 0x01, 0x00, 0x00, 0x0A]))  # 300 per mille
    assert sdo(drive, 0x40, 0x6071)[:2] == struct.pack("<h", 300)
    assert sdo(drive, 0x40, 0x6071)[:2] == struct.pack("<h", 300)
