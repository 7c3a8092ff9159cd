"""The virtual ESC: AL state machine with status codes, EEPROM interface, SM watchdog."""

from __future__ import annotations

import struct

import pytest

from runtime.backends import pdo
from runtime.virtual import esc as e
from runtime.virtual import statemachine as sm
from runtime.virtual.drive import DriveIdentity, VirtualDrive
from runtime.virtual.sii import MemoryLayout, crc8


@pytest.fixture
def drive() -> VirtualDrive:
    return VirtualDrive(DriveIdentity("drive", 0xFB, 0x1234, 0x10000, 42, 20000, 0.17, 1e-4))


def request_state(esc: e.Esc, state: int) -> None:
    esc.write(e.AL_CONTROL, struct.pack("<H", state), 0.0)


def configure_mailbox(esc: e.Esc, layout: MemoryLayout = MemoryLayout()) -> None:
    esc.write(e.SM_BASE, struct.pack("<HHBBBB", layout.mbx_out, 128, 0x26, 0, 1, 0), 0.0)
    esc.write(e.SM_BASE + 8, struct.pack("<HHBBBB", layout.mbx_in, 128, 0x22, 0, 1, 0), 0.0)


def configure_process_data(esc: e.Esc, rx: int, tx: int, layout: MemoryLayout = MemoryLayout()) -> None:
    esc.write(e.SM_BASE + 16, struct.pack("<HHBBBB", layout.outputs, rx, 0x64, 0, 1, 0), 0.0)
    esc.write(e.SM_BASE + 24, struct.pack("<HHBBBB", layout.inputs, tx, 0x20, 0, 1, 0), 0.0)


def test_eeprom_interface_reads_identity(drive: VirtualDrive) -> None:
    esc = drive.esc
    assert struct.unpack_from("<H", esc.mem, e.EEP_CONTROL)[0] & e.EEPROM_READ_8
    esc.write(e.EEP_CONTROL, struct.pack("<HHH", 0x0100, 0x0008, 0), 0.0)  # read, word 0x08 (SOEM's ed)
    assert esc.read(e.EEP_DATA, 8) == struct.pack("<II", 0xFB, 0x1234)
    assert crc8(drive.esc.eeprom[:14]) == drive.esc.eeprom[14]
    esc.write(e.EEP_CONTROL, struct.pack("<HHH", 0x0100, 0x0018, 0), 0.0)  # standard mailbox words
    assert esc.read(e.EEP_DATA, 8) == struct.pack("<HHHH", 0x1000, 128, 0x1080, 128)


def test_al_needs_a_valid_mailbox_for_preop(drive: VirtualDrive) -> None:
    esc = drive.esc
    request_state(esc, e.PREOP)
    assert (esc.al_status, esc.al_status_code) == (e.INIT | e.ERROR_FLAG, e.AL_INVALID_MAILBOX)
    configure_mailbox(esc)
    request_state(esc, e.PREOP)
    assert esc.al_status & e.ERROR_FLAG  # the error holds until acknowledged
    request_state(esc, e.PREOP | e.ERROR_FLAG)
    assert (esc.al_status, esc.al_status_code) == (e.PREOP, e.AL_OK)


@pytest.mark.parametrize(("start", "target", "code"), [
    (e.INIT, e.SAFEOP, e.AL_INVALID_CHANGE), (e.INIT, e.OP, e.AL_INVALID_CHANGE),
    (e.PREOP, e.OP, e.AL_INVALID_CHANGE), (e.INIT, e.BOOT, e.AL_NO_BOOTSTRAP), (e.INIT, 0x05, e.AL_UNKNOWN_STATE)])
def test_invalid_transitions(drive: VirtualDrive, start: int, target: int, code: int) -> None:
    esc = drive.esc
    configure_mailbox(esc)
    if start == e.PREOP:
        request_state(esc, e.PREOP)
    request_state(esc, target)
    assert (esc.state, esc.al_status_code, bool(esc.al_status & e.ERROR_FLAG)) == (start, code, True)


def test_safeop_checks_the_sync_managers_against_the_mapping(drive: VirtualDrive) -> None:
    esc = drive.esc
    configure_mailbox(esc)
    request_state(esc, e.PREOP)
    rx, tx = drive.pdo_sizes()  # the power-on mapping: 6 bytes out, 6 in
    assert (rx, tx) == (6, 6)
    configure_process_data(esc, pdo.RX_SIZE, tx)
    request_state(esc, e.SAFEOP)
    assert (esc.state, esc.al_status_code) == (e.PREOP, e.AL_INVALID_OUTPUTS)
    configure_process_data(esc, rx, tx)
    request_state(esc, e.SAFEOP | e.ERROR_FLAG)
    assert (esc.al_status, esc.al_status_code) == (e.SAFEOP, e.AL_OK)
    request_state(esc, e.OP)  # no outputs received yet
    assert (esc.state, esc.al_status_code) == (e.SAFEOP, e.AL_SM_WATCHDOG)


def _to_op(drive: VirtualDrive, now_s: float) -> None:
    esc = drive.esc
    configure_mailbox(esc)
    request_state(esc, e.PREOP)
    rx, tx = drive.pdo_sizes()
    configure_process_data(esc, rx, tx)
    request_state(esc, e.SAFEOP)
    struct.pack_into("<IHBBHBBB", esc.mem, e.FMMU_BASE, 0, rx, 0, 7, 0x1100, 0, 2, 1)
    assert esc.logical(2, 0, bytearray(rx), now_s)
    request_state(esc, e.OP)
    assert esc.al_status == e.OP


def test_sm_watchdog_drops_to_safeop_with_error_and_removes_torque(drive: VirtualDrive) -> None:
    _to_op(drive, now_s=10.0)
    drive.state, drive.torque_command_nm = sm.OPERATION_ENABLED, 0.1
    assert drive.esc.sm_watchdog_s() == pytest.approx(0.1)  # 1000 * (2498 + 2) * 40 ns
    assert not drive.esc.check_watchdog(10.09)
    assert drive.esc.check_watchdog(10.11)
    assert (drive.esc.al_status, drive.esc.al_status_code) == (e.SAFEOP | e.ERROR_FLAG, e.AL_SM_WATCHDOG)
    assert drive.torque_command_nm == 0.0 and drive.state == sm.FAULT and drive.error_code == 0x8250
    request_state(drive.esc, e.OP)  # no acknowledge: the drive stays in SAFE-OP + error
    assert drive.esc.al_status == e.SAFEOP | e.ERROR_FLAG


def test_power_on_forgets_mapping_and_address(drive: VirtualDrive) -> None:
    _to_op(drive, 0.0)
    drive.esc.write(0x0010, struct.pack("<H", 0x1001), 0.0)
    drive.power_on()
    assert (drive.esc.state, drive.esc.station_address, drive.pdo_sizes()) == (e.INIT, 0, (6, 6))
