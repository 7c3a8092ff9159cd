"""One EtherCAT slave controller (ESC): registers, SyncManagers, FMMUs, AL state machine.

Addresses and semantics follow the Beckhoff ESC datasheet (section II, registers) and
ETG.1000.4/.6, as far as SOEM uses them:

- 0x0000..0x000F identity of the ESC (read only), 0x0010 station address, 0x0012 alias;
- 0x0110 DL status (read only): port 0 communicating, port 1 open or closed (topology);
- 0x0120 AL control -> 0x0130 AL status, 0x0134 AL status code (the state machine);
- 0x0400 watchdog divider, 0x0420 SM watchdog time, 0x0440 SM watchdog status;
- 0x0500..0x050F the SII EEPROM interface (read command at 0x0502, address 0x0504,
  8 data bytes at 0x0508);
- 0x0600 + 16n FMMU n, 0x0800 + 8n SyncManager n; mailbox status in SM status bit 3;
- 0x1000.. process RAM holding the SyncManager buffers.

Working counter rules (ETG.1000.4 table 15): a read adds 1, a write 1, a read-write 3;
a logical read-write adds 1 for a read FMMU and 2 for a write FMMU that it hits. An
access to a mailbox buffer that is not accessible (read of an empty SM1, write of a
full SM0) is not counted.
"""

from __future__ import annotations

import struct
from typing import Protocol

from runtime.virtual.sii import MemoryLayout

MEMORY_SIZE = 0x2000
AL_CONTROL, AL_STATUS, AL_STATUS_CODE = 0x0120, 0x0130, 0x0134
EEP_CONTROL, EEP_ADDRESS, EEP_DATA = 0x0502, 0x0504, 0x0508
WD_DIVIDER, WD_TIME_PD, WD_STATUS_PD = 0x0400, 0x0420, 0x0440
FMMU_BASE, SM_BASE = 0x0600, 0x0800
INIT, PREOP, BOOT, SAFEOP, OP = 0x01, 0x02, 0x03, 0x04, 0x08
ERROR_FLAG = 0x10
STATE_NAMES = {INIT: "INIT", PREOP: "PRE-OP", BOOT: "BOOT", SAFEOP: "SAFE-OP", OP: "OP"}
# AL status codes (ETG.1000.6 table 11)
AL_OK = 0x0000
AL_INVALID_CHANGE = 0x0011
AL_UNKNOWN_STATE = 0x0012
AL_NO_BOOTSTRAP = 0x0013
AL_INVALID_MAILBOX = 0x0016
AL_SM_WATCHDOG = 0x001B
AL_INVALID_OUTPUTS = 0x001D
AL_INVALID_INPUTS = 0x001E
EEPROM_READ_8 = 0x0040  # status bit: the data register holds 8 bytes
STANDARD_WD_DIVIDER = 2498  # 0x0400 at which a watchdog tick is 100 µs ((2498 + 2) * 40 ns)
# registers a master cannot write (first, last + 1)
_READ_ONLY = ((0x0000, 0x0010), (0x0110, 0x0112), (0x0130, 0x0136), (0x0440, 0x0444))
_LAYOUT_REGISTERS = (FMMU_BASE, SM_BASE + 8 * 8)  # FMMUs and SyncManagers: the cached layout


class Application(Protocol):
    """What the ESC asks of the device behind it (the drive's firmware)."""

    def pdo_sizes(self) -> tuple[int, int]:
        """(RxPDO bytes, TxPDO bytes) of the current mapping."""

    def mailbox(self, request: bytes, state: int) -> bytes:
        """The response to one mailbox request received in AL state `state`."""

    def outputs_invalid(self, watchdog: bool) -> None:
        """Outputs are no longer valid: the master left OP, or (watchdog) the SM watchdog expired."""


class Esc:
    """The registers and memory of one slave; datagram access through `read`/`write`."""

    # SM/FMMU configurations of every ESC in the process, counted together: a compiled cyclic
    # frame checks this one number per frame instead of each slave's `generation`
    layout_changes = 0

    def __init__(self, eeprom: bytes, app: Application, layout: MemoryLayout = MemoryLayout(),
                 watchdog_divider: int = STANDARD_WD_DIVIDER, divider_read_only: bool = False) -> None:
        self.eeprom, self.app, self.layout = eeprom, app, layout
        self.mem = bytearray(MEMORY_SIZE)
        self.last = False  # last slave in the line: port 1 closed
        self.power_on_divider = watchdog_divider
        self.read_only = _READ_ONLY + (((WD_DIVIDER, WD_DIVIDER + 2),) if divider_read_only else ())
        self.power_on()

    def power_on(self) -> None:
        """Registers as after a reset: INIT, no station address, SyncManagers off."""
        m = self.mem
        m[:] = bytes(MEMORY_SIZE)
        m[0x0000], m[0x0001] = 0x11, 0x02  # type ET1100-like, revision
        struct.pack_into("<HBBBB", m, 0x0002, 1, 8, 8, 8, 0x0F)  # build, FMMUs, SMs, RAM kB, ports 0/1 MII
        struct.pack_into("<H", m, 0x0008, 0x0000)  # features: no DC (DC is optional, off here)
        struct.pack_into("<H", m, 0x0140, 0x0005)  # PDI control: SPI
        struct.pack_into("<H", m, WD_DIVIDER, self.power_on_divider)  # 2498: 100 us ticks at 25 MHz
        struct.pack_into("<H", m, 0x0410, 1000)  # PDI watchdog 100 ms
        struct.pack_into("<H", m, WD_TIME_PD, 1000)  # SM watchdog 100 ms
        struct.pack_into("<H", m, AL_STATUS, INIT)
        struct.pack_into("<H", m, EEP_CONTROL, EEPROM_READ_8)
        self.mbx_full = [False, False]  # SM0 (written by the master), SM1 (to be read)
        self.mbx_response = b""
        self.outputs_seen = False  # outputs written since SAFE-OP was entered
        self.last_output_s = 0.0
        self._sm_cache: dict[int, tuple[int, int, int, bool]] = {}
        self._fmmu_cache: dict[int, list[tuple[int, int, int]]] = {}
        self._logical_cache: dict[tuple[int, int, int], tuple[tuple[int, int, int], ...]] = {}
        self.generation = getattr(self, "generation", 0) + 1  # counts SM/FMMU configurations
        Esc.layout_changes += 1
        self._update_dl_status()

    # -- state ---------------------------------------------------------------------

    @property
    def station_address(self) -> int:
        return struct.unpack_from("<H", self.mem, 0x0010)[0]

    @property
    def al_status(self) -> int:
        return struct.unpack_from("<H", self.mem, AL_STATUS)[0]

    @property
    def state(self) -> int:
        return self.mem[AL_STATUS] & 0x0F  # the low byte holds the state

    @property
    def al_status_code(self) -> int:
        return struct.unpack_from("<H", self.mem, AL_STATUS_CODE)[0]

    def _set_status(self, state: int, code: int = AL_OK) -> None:
        error = ERROR_FLAG if code else 0
        struct.pack_into("<HxxH", self.mem, AL_STATUS, state | error, code)

    def _update_dl_status(self) -> None:
        # bit 0 PDI operational, bit 4 link port 0, bit 9 communication on port 0,
        # port 1: communication (bit 11, link bit 5) unless last in the line (loop closed, bit 10)
        status = 0x0001 | 0x0010 | 0x0200 | (0x0400 if self.last else 0x0020 | 0x0800)
        struct.pack_into("<H", self.mem, 0x0110, status)

    # -- SyncManagers ----------------------------------------------------------------

    def sm(self, n: int) -> tuple[int, int, int, bool]:
        """(start, length, control, enabled) of SyncManager n (decoded once per register write)."""
        cached = self._sm_cache.get(n)
        if cached is None:
            start, length, control, _, activate = struct.unpack_from("<HHBBB", self.mem, SM_BASE + 8 * n)
            cached = self._sm_cache[n] = (start, length, control, bool(activate & 0x01))
        return cached

    def sm_start(self, n: int) -> int:
        return self.sm(n)[0]

    def _sm_status_refresh(self) -> None:
        for n in (0, 1):
            status = self.mem[SM_BASE + 8 * n + 5] & ~0x08
            self.mem[SM_BASE + 8 * n + 5] = status | (0x08 if self.mbx_full[n] else 0)

    def _mailbox_area(self, n: int) -> tuple[int, int] | None:
        start, length, _, enabled = self.sm(n)
        return (start, start + length) if enabled and length and self.state != INIT else None

    # -- datagram access -------------------------------------------------------------

    def read(self, address: int, size: int) -> bytes | None:
        """The bytes a read returns, or None when the access is not counted."""
        if address + size > MEMORY_SIZE:
            return None
        area = self._mailbox_area(1)
        if area and address < area[1] and address + size > area[0]:
            if not self.mbx_full[1]:
                return None
            if address + size >= area[1]:  # reading the last byte frees the buffer
                self.mbx_full[1] = False
        self._sm_status_refresh()
        return bytes(self.mem[address:address + size])

    def write(self, address: int, data: bytes, now_s: float) -> bool:
        """Write `data`; False when the access is not counted."""
        end = address + len(data)
        if end > MEMORY_SIZE:
            return False
        area = self._mailbox_area(0)
        if area and address < area[1] and end > area[0]:
            if self.mbx_full[0]:
                return False
        repeat_before = self.mem[SM_BASE + 8 + 6] & 0x02
        saved = [bytes(self.mem[a:b]) for a, b in self.read_only]
        self.mem[address:end] = data
        for (a, b), old in zip(self.read_only, saved):
            self.mem[a:b] = old
        if address < _LAYOUT_REGISTERS[1] and end > _LAYOUT_REGISTERS[0]:
            self._sm_cache.clear()
            self._fmmu_cache.clear()
            self._logical_cache.clear()
            self.generation += 1
            Esc.layout_changes += 1
        self._after_write(address, end, now_s, area, repeat_before)
        return True

    def _after_write(self, address: int, end: int, now_s: float, mbx_area: tuple[int, int] | None,
                     repeat_before: int) -> None:
        if address <= AL_CONTROL < end:
            self._al_request(struct.unpack_from("<H", self.mem, AL_CONTROL)[0])
        if address <= EEP_CONTROL < end:
            self._eeprom_command()
        if mbx_area and address < mbx_area[1] <= end:  # the last byte of SM0: mailbox full
            request = bytes(self.mem[mbx_area[0]:mbx_area[1]])
            self._mailbox(request)
        if address <= SM_BASE + 8 + 6 < end and self.mem[SM_BASE + 8 + 6] & 0x02 != repeat_before:
            self._mailbox_repeat()
        self._sm_status_refresh()

    def _mailbox(self, request: bytes) -> None:
        self.mbx_full[0] = True
        response = self.app.mailbox(request, self.state)
        self.mbx_full[0] = False  # the firmware has taken the request
        area = self._mailbox_area(1)
        if area is None:
            return
        self.mbx_response = response[:area[1] - area[0]]
        self.mem[area[0]:area[1]] = self.mbx_response + bytes(area[1] - area[0] - len(self.mbx_response))
        self.mbx_full[1] = True

    def _mailbox_repeat(self) -> None:
        """Repeat request (SM1 activate bit 1): present the last response again, then ack."""
        area = self._mailbox_area(1)
        if area and self.mbx_response:
            self.mem[area[0]:area[0] + len(self.mbx_response)] = self.mbx_response
            self.mbx_full[1] = True
        ack = self.mem[SM_BASE + 8 + 6] & 0x02
        self.mem[SM_BASE + 8 + 7] = (self.mem[SM_BASE + 8 + 7] & ~0x02) | ack

    # -- EEPROM ----------------------------------------------------------------------

    def _eeprom_command(self) -> None:
        control = struct.unpack_from("<H", self.mem, EEP_CONTROL)[0]
        command = (control >> 8) & 0x07
        if command == 0x01:  # read: 8 bytes from the word address
            word = struct.unpack_from("<I", self.mem, EEP_ADDRESS)[0]
            chunk = self.eeprom[2 * word:2 * word + 8]
            self.mem[EEP_DATA:EEP_DATA + 8] = chunk + b"\xff" * (8 - len(chunk))
        # the interface is never busy and reports no error; write/reload are not emulated
        struct.pack_into("<H", self.mem, EEP_CONTROL, EEPROM_READ_8)

    # -- AL state machine --------------------------------------------------------------

    def _al_request(self, control: int) -> None:
        requested, ack = control & 0x0F, control & ERROR_FLAG
        status = self.al_status
        if status & ERROR_FLAG and not ack:
            return  # an error indication holds until the master acknowledges it
        current = status & 0x0F
        if requested not in STATE_NAMES:
            return self._set_status(current, AL_UNKNOWN_STATE)
        if requested == BOOT:
            return self._set_status(current, AL_NO_BOOTSTRAP)
        code = self._transition_refused(current, requested)
        if code:
            return self._set_status(current, code)
        if requested < SAFEOP or (requested == SAFEOP and current == OP):
            self.app.outputs_invalid(watchdog=False)
        if requested == SAFEOP and current != SAFEOP:
            self.outputs_seen = False
        if requested == INIT:
            self.mbx_full = [False, False]
        self._set_status(requested)

    def _transition_refused(self, current: int, requested: int) -> int:
        """The AL status code refusing current -> requested, or 0 to allow it."""
        if requested <= current or requested == INIT:
            return AL_OK
        if current == INIT and requested != PREOP:
            return AL_INVALID_CHANGE
        if current == PREOP and requested == OP:
            return AL_INVALID_CHANGE
        if requested == PREOP:
            return self._check_mailbox()
        if requested == SAFEOP:
            return self._check_process_data()
        return AL_OK if self.outputs_seen else AL_SM_WATCHDOG  # SAFE-OP -> OP needs valid outputs

    def _check_mailbox(self) -> int:
        lay = self.layout
        expected = ((lay.mbx_out, lay.mbx_size), (lay.mbx_in, lay.mbx_size))
        for n, (start, length) in enumerate(expected):
            s, l, _, enabled = self.sm(n)
            if (s, l, enabled) != (start, length, True):
                return AL_INVALID_MAILBOX
        return AL_OK

    def _check_process_data(self) -> int:
        rx_size, tx_size = self.app.pdo_sizes()
        for n, start, size, code in ((2, self.layout.outputs, rx_size, AL_INVALID_OUTPUTS),
                                     (3, self.layout.inputs, tx_size, AL_INVALID_INPUTS)):
            s, l, _, enabled = self.sm(n)
            if size and (s, l, enabled) != (start, size, True):
                return code
        return AL_OK

    # -- process data --------------------------------------------------------------------

    def fmmus(self, kind: int) -> list[tuple[int, int, int]]:
        """(logical start, length, physical start) of each active FMMU of `kind` (1 read, 2 write),
        decoded once per write to the FMMU registers."""
        cached = self._fmmu_cache.get(kind)
        if cached is None:
            cached = self._fmmu_cache[kind] = self._decode_fmmus(kind)
        return cached

    def _decode_fmmus(self, kind: int) -> list[tuple[int, int, int]]:
        found = []
        for n in range(8):
            logical, length, _, _, physical, _, fkind, active = struct.unpack_from("<IHBBHBBB", self.mem,
                                                                                   FMMU_BASE + 16 * n)
            if active & 0x01 and length and fkind & kind:
                found.append((logical, length, physical))
        return found

    def logical(self, kind: int, address: int, data: bytearray, now_s: float) -> bool:
        """Move bytes between the frame and memory through the FMMUs of `kind`.

        kind 2 (write): frame -> memory; kind 1 (read): memory -> frame. Returns whether
        an FMMU was hit. Byte granularity: bit-wise FMMUs are not emulated.
        """
        key = (kind, address, len(data))
        plan = self._logical_cache.get(key)
        if plan is None:
            plan = self._logical_cache[key] = self.logical_plan(kind, address, len(data))
        mem = self.mem
        for frame, memory, size in plan:
            if kind == 2:
                mem[memory:memory + size] = data[frame:frame + size]
            else:
                data[frame:frame + size] = mem[memory:memory + size]
        if plan and kind == 2:
            self.outputs_seen, self.last_output_s = True, now_s
        return bool(plan)

    def logical_plan(self, kind: int, address: int, size: int) -> tuple[tuple[int, int, int], ...]:
        """(frame offset, memory address, bytes) of each FMMU of `kind` a logical datagram hits;
        worked out once per datagram shape and FMMU configuration."""
        plan = []
        for logical, length, physical in self.fmmus(kind):
            start, end = max(address, logical), min(address + size, logical + length)
            if start < end:
                plan.append((start - address, physical + start - logical, end - start))
        return tuple(plan)

    # -- watchdog ------------------------------------------------------------------------------

    @property
    def watchdog_divider(self) -> int:
        return struct.unpack_from("<H", self.mem, WD_DIVIDER)[0]

    def sm_watchdog_s(self) -> float:
        """The SM watchdog time: 0x0420 ticks of (0x0400 + 2) * 40 ns; 0 = off."""
        ticks, = struct.unpack_from("<H", self.mem, WD_TIME_PD)
        return ticks * (self.watchdog_divider + 2) * 40e-9

    def watchdog_due_s(self) -> float | None:
        """When the SM watchdog expires if no outputs come (monotonic s), None while it is not armed."""
        timeout = self.sm_watchdog_s()
        _, _, control, enabled = self.sm(2)
        if self.state != OP or not timeout or not enabled or not control & 0x40:
            return None
        return self.last_output_s + timeout

    def check_watchdog(self, now_s: float) -> bool:
        """In OP, with outputs that trigger the watchdog: drop to SAFE-OP + error when
        no outputs arrived for the watchdog time. Returns True when it expired now."""
        due = self.watchdog_due_s()
        if due is None or now_s <= due:
            return False
        start, length, _, _ = self.sm(2)
        self.mem[start:start + length] = bytes(length)  # outputs cleared
        self._set_status(SAFEOP, AL_SM_WATCHDOG)
        struct.pack_into("<H", self.mem, WD_STATUS_PD, 0)
        self.app.outputs_invalid(watchdog=True)
        return True
