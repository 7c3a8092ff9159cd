"""A virtual CiA 402 drive in Cyclic Synchronous Torque mode: the firmware behind one ESC.

Each process-data cycle (`exchange`) the drive reads its RxPDO from the SM2 buffer
through its current PDO mapping, steps the CiA 402 state machine on the controlword,
and commands target torque + torque offset while operation is enabled in OP and mode
0x6060 is CST; it writes its TxPDO (statusword, position, velocity, torque, error code)
into the SM3 buffer from the shaft it drives. Outputs are ignored outside OP.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from runtime.backends import cia402, pdo
from runtime.backends.cia402 import DriveState
from runtime.virtual import esc as esc_mod
from runtime.virtual.coe import ObjectDictionary, SdoServer
from runtime.virtual.esc import Esc
from runtime.virtual.sii import MemoryLayout, build_image

RPDO_TIMEOUT = 0x8250  # CiA 301: RPDO timeout, raised when the SM watchdog expires


@dataclass(frozen=True, slots=True)
class DriveIdentity:
    """What a virtual drive reports and how it scales its units."""

    name: str
    vendor_id: int
    product_code: int
    revision: int
    serial: int
    scaling: pdo.Scaling
    complete_access: bool = True


class VirtualDrive:
    """One drive: object dictionary, SDO server, CiA 402 state; implements esc.Application."""

    def __init__(self, identity: DriveIdentity, layout: MemoryLayout = MemoryLayout()) -> None:
        self.identity, self.layout = identity, layout
        self.esc = Esc(self._eeprom(), self, layout)
        self.power_on()

    def _eeprom(self) -> bytes:
        i = self.identity
        return build_image(i.vendor_id, i.product_code, i.revision, i.serial, i.name,
                           pdo.RX_SIZE, pdo.TX_SIZE, i.complete_access, self.layout)

    def power_on(self) -> None:
        """Power cycle: the ESC resets and the drive forgets its mapping and state."""
        i = self.identity
        self.od = ObjectDictionary(i.vendor_id, i.product_code, i.revision, i.serial,
                                   round(i.scaling.rated_torque_nm * 1000))
        self.sdo = SdoServer(self.od, self.layout.mbx_size)
        self.esc.power_on()
        self.state = DriveState.SWITCH_ON_DISABLED
        self.previous_controlword = 0
        self.error_code = 0
        self.torque_command_nm = 0.0

    # -- esc.Application ---------------------------------------------------------------

    def pdo_sizes(self) -> tuple[int, int]:
        return self.od.pdo_size(pdo.RX_ASSIGN_INDEX), self.od.pdo_size(pdo.TX_ASSIGN_INDEX)

    def mailbox(self, request: bytes, state: int) -> bytes:
        return self.sdo.handle(request, pdo_config_allowed=state == esc_mod.PREOP)

    def outputs_invalid(self, watchdog: bool) -> None:
        self.torque_command_nm = 0.0
        if watchdog:
            self.raise_fault(RPDO_TIMEOUT)
        elif self.state is not DriveState.FAULT:
            self.state = DriveState.SWITCH_ON_DISABLED

    # -- faults ----------------------------------------------------------------------------

    def raise_fault(self, code: int) -> None:
        """Enter FAULT with `code` in 0x603F; torque off until a reset edge and a new enable."""
        self.state, self.error_code, self.torque_command_nm = DriveState.FAULT, code, 0.0

    # -- the process data cycle ---------------------------------------------------------------

    def take_outputs(self) -> None:
        """Read the RxPDO and step the state machine (in OP only)."""
        if self.esc.state != esc_mod.OP:
            self.torque_command_nm = 0.0
            return
        start, _, _, _ = self.esc.sm(2)
        at = start
        for entry in self.od.assigned_entries(pdo.RX_ASSIGN_INDEX):
            entry.value = struct.unpack_from("<" + entry.fmt, self.esc.mem, at)[0]
            at += entry.size
        controlword = self.od.objects[0x6040][0].value
        before = self.state
        self.state = cia402.next_state(self.state, controlword, self.previous_controlword)
        if before is DriveState.FAULT and self.state is not DriveState.FAULT:
            self.error_code = 0
        self.previous_controlword = controlword
        mode = self.od.objects[0x6060][0].value
        self.od.objects[0x6061][0].value = mode
        on = self.state is DriveState.OPERATION_ENABLED and mode == pdo.MODE_CST
        permille = self.od.objects[0x6071][0].value + self.od.objects[0x60B2][0].value
        self.torque_command_nm = self.identity.scaling.torque_nm(permille) if on else 0.0

    def give_inputs(self, position_rad: float, velocity_rad_s: float, torque_nm: float) -> None:
        """Write the TxPDO from the shaft's state (SAFE-OP and OP)."""
        s, o = self.identity.scaling, self.od.objects
        o[0x6041][0].value = self.statusword()
        o[0x6064][0].value = _int32(s.position_counts(position_rad))
        o[0x606C][0].value = _int32(s.velocity_units(velocity_rad_s))
        o[0x6077][0].value = s.torque_permille(torque_nm)
        o[0x603F][0].value = self.error_code
        start, _, _, _ = self.esc.sm(3)
        at = start
        for entry in self.od.assigned_entries(pdo.TX_ASSIGN_INDEX):
            struct.pack_into("<" + entry.fmt, self.esc.mem, at, entry.value)
            at += entry.size

    def statusword(self) -> int:
        return cia402.STATUSWORD_OF[self.state] | cia402.SW_REMOTE

    def describe(self) -> dict[str, object]:
        """The drive's state for the control socket and for tests."""
        e = self.esc
        return {"al_state": esc_mod.STATE_NAMES.get(e.state, hex(e.state)), "al_error": bool(e.al_status & 0x10),
                "al_status_code": e.al_status_code, "cia402": self.state.value, "statusword": self.statusword(),
                "error_code": self.error_code, "torque_command_nm": self.torque_command_nm,
                "station_address": e.station_address, "sm_watchdog_s": e.sm_watchdog_s()}


def _int32(value: int) -> int:
    """Wrap to INT32 as a drive's position counter does."""
    return (value + 0x80000000) % 0x100000000 - 0x80000000
