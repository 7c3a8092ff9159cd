"""A virtual CiA 402 drive in Cyclic Synchronous Torque mode: the firmware behind one ESC.

Each process-data cycle (`take_outputs`) the drive reads its RxPDO from the SM2 buffer
through its current PDO mapping, steps its CiA 402 state machine
(`runtime/virtual/statemachine.py`) on the controlword, and commands target torque +
torque offset while operation is enabled in OP and mode 0x6060 is CST; `give_inputs`
writes its TxPDO (statusword, position, velocity, torque, error code) into the SM3
buffer from the shaft it drives. Outputs are ignored outside OP.

The drive side is written from the standard on its own (its state machine, object
dictionary, PDO packing and units), not from the master's `cia402` / `pdo` modules,
so that an end-to-end test catches a misreading on either side. The PDO layout is
compiled once per mapping change into one `struct.Struct` per direction; with the CST
mapping the cycle keeps the mapped objects' values as the tuples of its struct calls
and puts them into the object dictionary when something reads it (`_entries_from_cycle`).
"""

from __future__ import annotations

import math
import operator
import struct
from dataclasses import dataclass

from runtime.virtual import esc as esc_mod
from runtime.virtual import sdoinfo
from runtime.virtual import statemachine as sm
from runtime.virtual.coe import RX_ASSIGN, TX_ASSIGN, Entry, ObjectDictionary, SdoServer
from runtime.virtual.esc import Esc
from runtime.virtual.sii import MemoryLayout, build_image

RPDO_TIMEOUT = 0x8250  # CiA 301: RPDO timeout, raised when the SM watchdog expires
MODE_CST = 10  # 0x6060: cyclic synchronous torque
INT16_MIN, INT16_MAX = -0x8000, 0x7FFF
INT32_MIN, INT32_MAX = -0x80000000, 0x7FFFFFFF
STEP_MEMORY = 256  # state machine answers remembered (state, controlword, previous, 0x605A)
# the cycle's constants and calls as module globals: one lookup each per frame, not two
_AL_STATUS, _OP, _FAULT, _ENABLED = esc_mod.AL_STATUS, esc_mod.OP, sm.FAULT, sm.OPERATION_ENABLED
_NOT_QUICK_STOP = ~sm.QUICK_STOP_BIT
_STATUSWORD = {state: word | sm.REMOTE for state, word in sm.STATUSWORD.items()}  # 0x6041 of each state, remote
_floor = math.floor


@dataclass(frozen=True, slots=True)
class DriveIdentity:
    """What a virtual drive reports, how its encoder and units are scaled, and its quirks."""

    name: str
    vendor_id: int
    product_code: int
    revision: int
    serial: int
    counts_per_rev: int  # encoder increments per revolution (0x6064)
    rated_torque_nm: float  # 0x6076 (kept in mN*m): 0x6071 / 0x6077 are per mille of it
    velocity_rad_s_per_unit: float  # one unit of 0x606C
    direction: int = 1
    complete_access: bool = True  # announced in the SII general category
    quirks: Quirks | None = None


@dataclass(frozen=True, slots=True)
class Quirks:
    """Behaviours of drives that are not our own, to test the master against.

    Attributes:
        complete_access_ignored: CA downloads are acknowledged and not kept.
        complete_access_refused: CA downloads are aborted (0x06010000).
        watchdog_divider: 0x0400 at power-on (2498 = 100 µs ticks, the standard).
        divider_read_only: writes to 0x0400 do not take.
        quick_stop_option: 0x605A; 5..8 hold quick stop active until disable voltage.
    """

    complete_access_ignored: bool = False
    watchdog_divider: int = esc_mod.STANDARD_WD_DIVIDER
    divider_read_only: bool = False
    quick_stop_option: int = 2
    complete_access_refused: bool = False


class PdoLayout:
    """The mapped entries of one direction and the one struct that packs them all."""

    def __init__(self, entries: list[Entry]) -> None:
        self.entries = entries
        self.packer = struct.Struct("<" + "".join(e.fmt for e in entries))
        self.unpack_from, self.pack_into = self.packer.unpack_from, self.packer.pack_into


class VirtualDrive:
    """One drive: object dictionary, SDO server, CiA 402 state; implements esc.Application."""

    def __init__(self, identity: DriveIdentity, layout: MemoryLayout = MemoryLayout()) -> None:
        self.identity, self.layout = identity, layout
        self.quirks = identity.quirks or Quirks()
        self.esc = Esc(self._eeprom(), self, layout, self.quirks.watchdog_divider, self.quirks.divider_read_only)
        self.power_on()

    def _eeprom(self) -> bytes:
        i = self.identity
        rx, tx = (sum(size for _, size in objects) for objects in (CST_RX, CST_TX))
        return build_image(i.vendor_id, i.product_code, i.revision, i.serial, i.name, rx, tx,
                           i.complete_access, self.layout)

    def power_on(self) -> None:
        """Power cycle: the ESC resets and the drive forgets its mapping and state."""
        i, q = self.identity, self.quirks
        self.od = ObjectDictionary(i.vendor_id, i.product_code, i.revision, i.serial,
                                   round(i.rated_torque_nm * 1000), q.quick_stop_option, q.complete_access_ignored,
                                   q.complete_access_refused)
        self.sdo = SdoServer(self.od, self.layout.mbx_size)
        self.esc.power_on()
        self.state = sm.SWITCH_ON_DISABLED
        self.previous_controlword = 0
        self.quick_stop_held = False
        self.error_code = 0
        self.torque_command_nm = 0.0
        self._compiled_version = self._compiled_generation = -1
        self._rx_values = self._tx_values = None  # the last cycle's PDO values, not yet in the OD
        self._steps: dict[tuple[str, int, int, int], str] = {}
        o = self.od.objects
        self._controlword, self._mode, self._mode_shown = o[0x6040][0], o[0x6060][0], o[0x6061][0]
        self._target, self._offset = o[0x6071][0], o[0x60B2][0]
        self._inputs = (o[0x6041][0], o[0x6064][0], o[0x606C][0], o[0x6077][0], o[0x603F][0])
        self._rated, self._quick_stop_option = o[0x6076][0], o[0x605A][0]
        self._counts_per_rad, self._units_per_rad_s = i.counts_per_rev / (2.0 * math.pi), 1.0 / i.velocity_rad_s_per_unit
        self._direction = i.direction

    # -- esc.Application ---------------------------------------------------------------

    def pdo_sizes(self) -> tuple[int, int]:
        return self.od.pdo_size(RX_ASSIGN), self.od.pdo_size(TX_ASSIGN)

    def mailbox(self, request: bytes, state: int) -> bytes:
        self._entries_from_cycle()  # an SDO upload of a mapped object sees the last cycle's value
        if sdoinfo.is_request(request):
            return self.sdo.framed(sdoinfo.answer(self.od, request))
        return self.sdo.handle(request, pdo_config_allowed=state == esc_mod.PREOP)

    def outputs_invalid(self, watchdog: bool) -> None:
        self.torque_command_nm = 0.0
        if watchdog:
            self.raise_fault(RPDO_TIMEOUT)
        elif self.state != sm.FAULT:
            self.state = sm.SWITCH_ON_DISABLED

    # -- faults and inputs of the drive ------------------------------------------------------

    def raise_fault(self, code: int) -> None:
        """Enter FAULT with `code` in 0x603F; torque off until a reset edge and a new enable."""
        self.state, self.error_code, self.torque_command_nm = sm.FAULT, code, 0.0

    def quick_stop_input(self, active: bool) -> None:
        """The drive's quick-stop input (a digital input many drives have): while active it
        acts as the controlword's quick stop command, whatever the master sends."""
        self.quick_stop_held = active

    # -- the process data cycle ---------------------------------------------------------------

    def _entries_from_cycle(self) -> None:
        """The mapped objects' values of the last cycle into the object dictionary. With the
        CST mapping the cycle keeps them as the two tuples its struct calls give and take,
        instead of nine attribute stores per frame; every reader of the entries outside the
        cycle (an SDO access, a new layout) calls this first, so it sees what it saw when
        the cycle stored them itself."""
        rx, tx = self._rx_values, self._tx_values
        if rx is not None:
            self._controlword.value, self._target.value, self._offset.value, self._mode.value = rx
            self._mode_shown.value = rx[3]
            self._rx_values = None
        if tx is not None:
            for entry, value in zip(self._inputs, tx):
                entry.value = value
            self._tx_values = None

    def _compile(self) -> None:
        """The layouts and buffer addresses, built again only after the mapping or the
        SyncManagers changed (per frame only the two precompiled structs run)."""
        self._entries_from_cycle()
        self._rx = PdoLayout(self.od.assigned_entries(RX_ASSIGN))
        self._tx = PdoLayout(self.od.assigned_entries(TX_ASSIGN))
        self._rx_start, self._tx_start = self.esc.sm_start(2), self.esc.sm_start(3)
        # the CST mapping itself (the master's, in its order): the cycle packs and unpacks its
        # values directly, without a loop over the entries (the same bytes)
        self._rx_cst = _same(self._rx.entries, (self._controlword, self._target, self._offset, self._mode))
        self._tx_cst = _same(self._tx.entries, self._inputs)
        self._compiled_version, self._compiled_generation = self.od.mapping_version, self.esc.generation

    def take_outputs(self) -> None:
        """Read the RxPDO and step the state machine (in OP only).

        Written for the cold caches of a shared machine (every attribute, global and call of
        the cycle costs µs after the drives' sleep, benchmarks/bench_ethercat.py): the
        state machine's remembered answer looked up here, the torque's arithmetic inline."""
        esc = self.esc
        if self._compiled_version != self.od.mapping_version or self._compiled_generation != esc.generation:
            self._compile()  # in every state: `give_inputs` of the same cycle relies on it
        if esc.mem[_AL_STATUS] & 0x0F != _OP:
            self.torque_command_nm = 0.0
            return
        if self._rx_cst:
            controlword, target, offset, mode = self._rx_values = self._rx.unpack_from(esc.mem, self._rx_start)
        else:
            rx = self._rx
            for entry, value in zip(rx.entries, rx.unpack_from(esc.mem, self._rx_start)):
                entry.value = value
            controlword, target, offset, mode = (self._controlword.value, self._target.value, self._offset.value,
                                                 self._mode.value)
            self._mode_shown.value = mode
        before = self.state
        key = (before, controlword & _NOT_QUICK_STOP if self.quick_stop_held else controlword,
               self.previous_controlword, self._quick_stop_option.value)
        state = self._steps.get(key)
        if state is None:
            state = self._step(key)
        self.state = state
        if before == _FAULT and state != _FAULT:
            self.error_code = 0
        self.previous_controlword = controlword
        if state == _ENABLED and mode == MODE_CST:
            self.torque_command_nm = self._direction * (target + offset) * self._rated.value * 1e-6
        else:
            self.torque_command_nm = 0.0

    def _step(self, key: tuple[str, int, int, int]) -> str:
        """`statemachine.step` of (state, controlword, previous, option), remembered: a pure
        function the drive asks the same few questions every cycle (bounded, so that a
        master's random controlwords cannot grow it)."""
        if len(self._steps) >= STEP_MEMORY:
            self._steps.clear()
        after = self._steps[key] = sm.step(*key)
        return after

    def give_inputs(self, position_rad: float, velocity_rad_s: float, torque_nm: float) -> None:
        """Write the TxPDO from the shaft's state (SAFE-OP and OP), after `take_outputs` of the
        same cycle (which compiles the layout after a change)."""
        direction = self._direction
        word = _STATUSWORD[self.state]
        counts = direction * _floor(position_rad * self._counts_per_rad)
        counts = (counts + 0x80000000) % 0x100000000 - 0x80000000  # a 32-bit counter wraps
        units = direction * round(velocity_rad_s * self._units_per_rad_s)
        units = INT32_MAX if units > INT32_MAX else INT32_MIN if units < INT32_MIN else units
        permille = direction * round(torque_nm * 1e6 / self._rated.value)
        permille = INT16_MAX if permille > INT16_MAX else INT16_MIN if permille < INT16_MIN else permille
        code = self.error_code
        esc = self.esc
        if self._tx_cst:
            self._tx_values = word, counts, units, permille, code  # the OD's values (_entries_from_cycle)
            self._tx.pack_into(esc.mem, self._tx_start, word, counts, units, permille, code)
        else:
            statusword, position, velocity, torque, error = self._inputs
            statusword.value, position.value, velocity.value, torque.value, error.value = (
                word, counts, units, permille, code)
            self._tx.pack_into(esc.mem, self._tx_start, *map(_VALUE, self._tx.entries))

    def statusword(self) -> int:
        return _STATUSWORD[self.state]

    def describe(self) -> dict[str, object]:
        """The drive's state for the control socket and for tests."""
        e = self.esc
        return {"al_state": esc_mod.STATE_NAMES.get(e.state, hex(e.state)), "al_error": bool(e.al_status & 0x10),
                "al_status_code": e.al_status_code, "cia402": self.state, "statusword": self.statusword(),
                "error_code": self.error_code, "torque_command_nm": self.torque_command_nm,
                "station_address": e.station_address, "sm_watchdog_s": e.sm_watchdog_s(),
                "watchdog_divider": e.watchdog_divider, "name": self.identity.name}


# the CST objects and their sizes in bytes, for the SII's SyncManager lengths (the drive's table)
CST_RX = ((0x6040, 2), (0x6071, 2), (0x60B2, 2), (0x6060, 1))
CST_TX = ((0x6041, 2), (0x6064, 4), (0x606C, 4), (0x6077, 2), (0x603F, 2))


_VALUE = operator.attrgetter("value")


def _same(entries: list[Entry], objects: tuple[Entry, ...]) -> bool:
    """Whether a PDO layout maps exactly these objects, in this order (identity, not value)."""
    return len(entries) == len(objects) and all(e is o for e, o in zip(entries, objects))
