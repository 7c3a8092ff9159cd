"""The EtherCAT backend: two CiA 402 drives in CST mode through pysoem (SOEM).

The only module that imports pysoem (tests/test_borders.py). Bring-up, in SOEM's order
(`ecx_config_init`, `ecx_config_map_group`, `ecx_statecheck`):

1. open the interface; `config_init` enumerates the slaves (INIT -> PRE-OP);
2. check each drive's identity (vendor, product code, revision if set) against the rig
   and refuse a mismatch, naming what was found;
3. `config_map`: SOEM calls `config_func` per slave in PRE-OP, where the CST mapping
   is written (0x1C12/0x1C13 cleared, 0x1600/0x1A00 mapped, assigned again), with or
   without CoE complete access, and read back with plain SDO uploads; with
   `complete_access: auto` a mapping that did not take by complete access is written
   again entry by entry (`mapping_access` says which way each drive took); SOEM then
   reads the mapping back, programs SM2/SM3 and the FMMUs, and requests SAFE-OP;
4. SM watchdog (0x0420) set in ticks of the drive's own divider (0x0400), or of the
   standard 100 µs divider written first when the wanted time does not fit the drive's;
   optional distributed clocks (SYNC0 at the loop period);
5. SAFE-OP checked; first process data with zero torque; OP requested and checked.

Every cycle `write` sends the outputs and receives the inputs (LRW) and checks the
working counter: a miss holds the last inputs and shows as `Sensors.bus_ok` False for
that cycle (`Sensors.bus_misses_in_row` counts); the supervisor holds the torques and
trips `bus_frame_loss` after `limits.bus_miss_trip_count` in a row. After
`ethercat.wkc_trip_misses` in a row, or a drive found out of OP by the AL state read
every `state_check_every` cycles, the backend declares the bus lost: `bus_ok` stays
False until the bus is opened again. The AL state read is no part of `write`: the loop
calls `between_cycles` after the cycle, when the frame is done (a caller that never
does gets the read inside `write` after twice the interval, so it is never skipped).
A drive fault (0x6041 bit 3) shows as `Sensors.drive_fault_code` /
`load_drive_fault_code` (0x603F, `cia402.error_text` gives the words) and trips
`drive_fault_motor` / `drive_fault_load`. Nothing is reset or re-enabled automatically.
"""

from __future__ import annotations

import struct

import pysoem

from runtime.backends import pdo
from runtime.backends.base import BackendStatus, Sensors
from runtime.backends.cia402 import error_text
from runtime.backends.ethercat_axis import DriveAxis, build_exchange
from runtime.backends.ethercat_setup import map_cst, set_sm_watchdog
from runtime.config.schema import EthercatDrive, Rig
from runtime.errors import BackendError

SII_GENERAL, SII_END, SII_START_WORD, COE_SDO_CA = 30, 0xFFFF, 0x40, 0x20
OP_ATTEMPTS = 200  # cycles of process data while waiting for OP
# what a drive answers when it refuses an SDO transfer or a register access
REFUSALS = (pysoem.SdoError, pysoem.WkcError, pysoem.MailboxError, pysoem.PacketError)


def scaling_of(drive: EthercatDrive) -> pdo.Scaling:
    return pdo.Scaling(drive.encoder_counts_per_rev, drive.rated_torque_nm, drive.velocity_rad_s_per_unit,
                       drive.direction)


def state_name(state: int) -> str:
    names = {pysoem.INIT_STATE: "INIT", pysoem.PREOP_STATE: "PRE-OP", pysoem.BOOT_STATE: "BOOT",
             pysoem.SAFEOP_STATE: "SAFE-OP", pysoem.OP_STATE: "OP"}
    text = names.get(state & 0x0F, f"state 0x{state:02X}")
    return text + (" + ERROR" if state & pysoem.STATE_ERROR else "")


def cyclic_calls(master: pysoem.CdefMaster, motor: pysoem.CdefSlave, load: pysoem.CdefSlave,
                 receive_timeout_us: int) -> tuple:
    """What one exchange calls, bound once (`ethercat_axis.build_exchange`): set the motor's
    and the load's outputs, send, receive, get both drives' inputs, and the receive timeout.
    The setters and getters of pysoem's `output` / `input` properties, taken from the
    properties themselves: one call each per cycle instead of a property lookup first."""
    kind = type(motor)
    bind = lambda function, slave: function.__get__(slave, kind)  # noqa: E731
    return (bind(kind.output.fset, motor), bind(kind.output.fset, load), master.send_processdata,
            master.receive_processdata, bind(kind.input.fget, motor), bind(kind.input.fget, load),
            receive_timeout_us)


class EtherCatBackend:
    """Two drives on EtherCAT (implements `runtime.backends.base.PlantBackend`)."""

    def __init__(self, rig: Rig) -> None:
        if rig.backend != "ethercat" or rig.ethercat is None:
            raise BackendError(f"rig {rig.name!r} has backend {rig.backend!r}; EtherCAT needs 'ethercat'")
        self.rig, self.bus, self.period_s = rig, rig.ethercat, rig.period_s
        self.motor = DriveAxis("motor", scaling_of(self.bus.motor))
        self.load = DriveAxis("load", scaling_of(self.bus.load))
        self.master: pysoem.CdefMaster | None = None
        self._opened = self._enabled = False
        self.misses_in_row = self.misses_total = self.cycles = 0
        self.bus_error = ""  # why the bus is considered lost, "" while it is fine
        self.expected_wkc = 0
        self.mapping_access: dict[str, str] = {}  # per axis: how its PDO mapping was written
        self.watchdog_setting: dict[str, str] = {}  # per axis: the SM watchdog as set
        self._state_checked_at = 0  # cycle of the last AL state read
        self._state_read_overdue = 2 * self.bus.state_check_every  # `write` reads it itself from here on

    # -- lifecycle -------------------------------------------------------------------

    def open(self) -> None:
        """Bring the bus to OP with both drives at zero torque (CiA 402 not enabled)."""
        master = pysoem.Master()
        try:
            master.open(self.bus.interface)
        except ConnectionError as exc:
            raise BackendError(f"cannot open EtherCAT interface {self.bus.interface!r}: {exc} "
                               "(raw sockets need root or CAP_NET_RAW)") from exc
        self.master = master
        try:
            self._bring_up(master)
        except BaseException:
            self.close()
            raise
        self._opened = True

    def _bring_up(self, master: pysoem.CdefMaster) -> None:
        found = master.config_init()
        if found <= 0:
            raise BackendError(f"no EtherCAT slave answers on {self.bus.interface!r}")
        self._check_identities(master)
        for axis, drive in self._drives():
            slave = master.slaves[drive.position - 1]
            complete = self._complete_access(slave)
            if not complete:
                slave._disable_complete_access()  # SOEM reads the mapping back without CA too
            slave.config_func = self._mapper(axis.name, slave, complete)
        master.config_map()
        self._check_sizes(master)
        for axis, drive in self._drives():
            slave = master.slaves[drive.position - 1]
            self.watchdog_setting[axis.name] = set_sm_watchdog(
                slave, f"{axis.name} drive at position {drive.position} ({slave.name})", self.bus.sm_watchdog_ms,
                REFUSALS)
        if self.bus.distributed_clocks:
            if not master.config_dc():  # ESC feature 0x0008 bit 2 on no slave
                raise BackendError(f"rig {self.rig.name}: distributed_clocks is on, but no drive on "
                                   f"{self.bus.interface} supports distributed clocks")
            for _, drive in self._drives():
                master.slaves[drive.position - 1].dc_sync(True, round(self.period_s * 1e9))
        self._require_state(master, pysoem.SAFEOP_STATE, "after the PDO mapping")
        self.expected_wkc = master.expected_wkc
        self._cyclic_slaves = (master.slaves[self.bus.motor.position - 1], master.slaves[self.bus.load.position - 1])
        self._io = cyclic_calls(master, *self._cyclic_slaves, self.bus.receive_timeout_us)
        self._cycle = build_exchange(self._io, self.motor, self.load, self.expected_wkc)
        self._exchange(0.0, 0.0)  # first process data: zero torque, drives not enabled
        self._go_op(master)

    def _drives(self) -> tuple[tuple[DriveAxis, EthercatDrive], ...]:
        return (self.motor, self.bus.motor), (self.load, self.bus.load)

    def _check_identities(self, master: pysoem.CdefMaster) -> None:
        problems = []
        for axis, drive in self._drives():
            if drive.position > len(master.slaves):
                problems.append(f"{axis.name} drive: no slave at position {drive.position} "
                                f"({len(master.slaves)} found)")
                continue
            slave = master.slaves[drive.position - 1]
            want = (self.bus.vendor_id, drive.product_code, drive.revision)
            got = (slave.man, slave.id, slave.rev if drive.revision is not None else None)
            if want != got:
                problems.append(f"{axis.name} drive at position {drive.position} ({slave.name}): "
                                f"vendor 0x{slave.man:08X}, product 0x{slave.id:08X}, revision 0x{slave.rev:08X}; "
                                f"the rig expects vendor 0x{want[0]:08X}, product 0x{want[1]:08X}"
                                + (f", revision 0x{want[2]:08X}" if want[2] is not None else ""))
        if problems:
            raise BackendError(f"rig {self.rig.name}: wrong drives on {self.bus.interface}, refusing to "
                               "configure them: " + "; ".join(problems))

    def _complete_access(self, slave: pysoem.CdefSlave) -> bool:
        """Whether to use CoE complete access: the rig's choice, or what the SII announces."""
        if self.bus.complete_access != "auto":
            return self.bus.complete_access == "on"
        word = SII_START_WORD
        for _ in range(64):  # walk the SII categories to "general" (type 30)
            kind, length = struct.unpack("<HH", slave.eeprom_read(word))
            if kind == SII_END:
                return False
            if kind == SII_GENERAL:
                return bool(slave.eeprom_read(word + 2 + 2)[1] & COE_SDO_CA)  # data byte 5: CoE details
            word += 2 + length
        return False

    def _mapper(self, axis: str, slave: pysoem.CdefSlave, complete: bool):  # noqa: ANN202 - pysoem callback
        rx, tx = self.bus.pdo.rx_pdo, self.bus.pdo.tx_pdo
        fallback = self.bus.complete_access == "auto"
        who = f"{axis} drive ({slave.name})"

        def config_func(position: int) -> None:
            self.mapping_access[axis] = map_cst(slave, who, rx, tx, complete, fallback, REFUSALS)

        return config_func

    def _check_sizes(self, master: pysoem.CdefMaster) -> None:
        for axis, drive in self._drives():
            slave = master.slaves[drive.position - 1]
            sizes = (len(slave.output), len(slave.input))
            if sizes != (pdo.RX_SIZE, pdo.TX_SIZE):
                raise BackendError(f"{axis.name} drive ({slave.name}): process data is {sizes[0]} bytes out, "
                                   f"{sizes[1]} in after mapping; CST needs {pdo.RX_SIZE} and {pdo.TX_SIZE}")

    def _require_state(self, master: pysoem.CdefMaster, state: int, when: str) -> None:
        if master.state_check(state, 50_000) == state:
            return
        master.read_state()
        details = [f"{axis.name}: {state_name(master.slaves[d.position - 1].state)}, AL status "
                   f"0x{master.slaves[d.position - 1].al_status:04X} "
                   f"{pysoem.al_status_code_to_string(master.slaves[d.position - 1].al_status)}"
                   for axis, d in self._drives()]
        raise BackendError(f"drives did not reach {state_name(state)} {when}: " + "; ".join(details))

    def _go_op(self, master: pysoem.CdefMaster) -> None:
        master.state = pysoem.OP_STATE
        master.write_state()
        for _ in range(OP_ATTEMPTS):
            self._exchange(0.0, 0.0)
            if master.state_check(pysoem.OP_STATE, 1000) == pysoem.OP_STATE:
                self.misses_in_row = 0
                return
        self._require_state(master, pysoem.OP_STATE, "when requested")

    def enable(self) -> None:
        """Start the CiA 402 enable sequence on both drives; torque follows once enabled.

        Ignored after a bus error (torque stays off until the bus is opened again; the
        loop has tripped on `Sensors.bus_ok`); a drive in fault stays disabled until
        `reset_faults` and a new `enable`.
        """
        if not self._opened:
            raise BackendError("cannot enable the EtherCAT drives: the bus is not open (call open() first)")
        if self.bus_error:
            return
        self.motor.enabled = self.load.enabled = self._enabled = True

    def disable(self) -> None:
        """Zero torque and shutdown (0x06) from the next cycle on."""
        self.motor.enabled = self.load.enabled = self._enabled = False

    def reset_faults(self) -> None:
        """The operator's reset: one rising edge of bit 7 to each drive in fault. Never automatic."""
        for axis in (self.motor, self.load):
            if axis.fault_code:
                axis.request_fault_reset()

    # -- the cycle ---------------------------------------------------------------------------

    def read(self, into: Sensors) -> None:
        """The inputs received with the last exchange (held over a missed cycle)."""
        m, l = self.motor, self.load
        into.motor_position_rad, into.motor_velocity_rad_s, into.motor_torque_nm = (
            m.position_rad, m.velocity_rad_s, m.torque_nm)
        into.load_position_rad, into.load_velocity_rad_s, into.load_torque_nm = (
            l.position_rad, l.velocity_rad_s, l.torque_nm)
        into.bus_misses_in_row = self.misses_in_row
        # every miss is shown: the supervisor holds the torques, then trips `bus_frame_loss`
        # at limits.bus_miss_trip_count (runtime/backends/base.py has the contract)
        into.bus_ok = not self.bus_error and self.misses_in_row == 0
        into.drive_fault_code, into.load_drive_fault_code = m.fault_code, l.fault_code

    def write(self, motor_torque_nm: float, load_torque_nm: float) -> None:
        """Send both torques and receive the inputs: one process-data exchange."""
        if not self._opened:
            raise BackendError("cannot write to the EtherCAT drives: the bus is not open (call open() first)")
        if (motor_torque_nm - motor_torque_nm) or (load_torque_nm - load_torque_nm):  # inf - inf, nan - nan: nan
            raise BackendError(f"torque command is not finite: motor {motor_torque_nm!r}, load {load_torque_nm!r} N*m")
        wkc = self._cycle(motor_torque_nm, load_torque_nm)
        if wkc != self.expected_wkc:
            self._missed(wkc)
        else:
            self.misses_in_row = 0
        self.cycles += 1
        if self.cycles >= self._state_read_overdue:
            self.between_cycles()  # nobody called it: the state read must not be skipped

    def between_cycles(self) -> None:
        """Work kept out of the exchange, for the loop to call once the cycle's frame is done:
        the AL state read (a slow FPRD round trip) every `state_check_every` cycles."""
        if self._opened and self.cycles - self._state_checked_at >= self.bus.state_check_every:
            self._state_checked_at = self.cycles
            self._state_read_overdue = self.cycles + 2 * self.bus.state_check_every
            self._check_al_state()

    def _exchange(self, motor_torque_nm: float, load_torque_nm: float) -> None:
        """An exchange outside the loop's cycle (bring-up, shutdown)."""
        wkc = self._cycle(motor_torque_nm, load_torque_nm)
        if wkc != self.expected_wkc:
            self._missed(wkc)
        else:
            self.misses_in_row = 0

    def _missed(self, wkc: int) -> None:
        """A cycle whose working counter is not the expected one: the last inputs are held."""
        self.misses_in_row += 1
        self.misses_total += 1
        if self.misses_in_row >= self.bus.wkc_trip_misses and not self.bus_error:
            self._lose_bus(f"working counter {wkc} instead of {self.expected_wkc} "
                           f"for {self.misses_in_row} cycles in a row")

    def _check_al_state(self) -> None:
        master = self.master
        if master.read_state() == pysoem.OP_STATE or self.bus_error:
            return
        lost = [f"{axis.name} drive {state_name(master.slaves[d.position - 1].state)} "
                f"(AL status 0x{master.slaves[d.position - 1].al_status:04X} "
                f"{pysoem.al_status_code_to_string(master.slaves[d.position - 1].al_status)})"
                for axis, d in self._drives() if master.slaves[d.position - 1].state != pysoem.OP_STATE]
        self._lose_bus("drive left OP: " + "; ".join(lost))

    def _lose_bus(self, why: str) -> None:
        """Latch a bus error: torque off until the bus is opened again (never re-enabled here)."""
        self.bus_error = why
        self.disable()

    # -- status and shutdown ------------------------------------------------------------------

    def status(self) -> BackendStatus:
        parts = [self.motor.describe(), self.load.describe()]
        if self.bus_error:
            parts.insert(0, f"bus lost: {self.bus_error}")
        fault = self.motor.fault_code or self.load.fault_code
        if fault:
            parts.append(f"drive fault {error_text(fault)}")
        parts += [f"{axis} mapped by {how}" for axis, how in self.mapping_access.items()]
        parts += [f"{axis} SM watchdog {setting}" for axis, setting in self.watchdog_setting.items()]
        return BackendStatus(kind="ethercat", opened=self._opened, enabled=self._enabled,
                             detail=f"{self.bus.interface}: " + "; ".join(parts),
                             counters={"cycles": self.cycles, "wkc_misses": self.misses_total,
                                       "wkc_misses_in_row": self.misses_in_row,
                                       "expected_wkc": self.expected_wkc})

    def close(self) -> None:
        """Zero torque, drives shut down, bus to INIT, interface closed (virtual drives that the
        rig starts are stopped around it: runtime/virtual/launcher.py)."""
        master, self.master = self.master, None
        if master is not None:
            self._shutdown_bus(master)
        self._opened = self._enabled = False

    def _shutdown_bus(self, master: pysoem.CdefMaster) -> None:
        self.master = master
        try:
            if self._opened:
                self.disable()
                for _ in range(3):
                    self._exchange(0.0, 0.0)
            master.state = pysoem.INIT_STATE
            master.write_state()
        finally:
            self.master = None
            master.close()
