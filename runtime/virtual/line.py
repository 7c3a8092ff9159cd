"""N virtual drives in a line, and the two-mass plant their motors drive.

Frame processing follows the order of a real line: the frame passes slave 1, then
slave 2, ...; each slave serves every datagram addressed to it as it passes and
increments the ADP of auto-increment datagrams. Frames carrying process data (LRD,
LWR, LRW) are the drives' cycle: every slave first takes its outputs, then the drives
apply their torques and the plant advances one period, then every slave puts its
inputs into the frame. So the inputs a master receives are the state at the end of
the period its outputs were applied over, as the simulator's `read` after `write`
gives them; the command-to-torque dead time is the plant's `network_delay_s`.

The master's cyclic frame (one logical datagram, the same every cycle) is served by a
plan compiled once per frame shape and SM/FMMU configuration (runtime/virtual/cyclic.py),
in the same order; every other frame, or any frame while a fault injection is armed,
by the general path, which parses it into datagrams.

Drives 1 and 2 are the motor and the load side of one plant (3 and 4 of a second one,
and so on); the rig's `sim` non-idealities are not emulated here.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from runtime.backends.sim_plant import TwoMassPlant
from runtime.config.schema import PlantParams
from runtime.virtual import frames as f
from runtime.virtual.cyclic import CyclicPlan
from runtime.virtual.drive import VirtualDrive
from runtime.virtual.esc import Esc


@dataclass
class Faults:
    """Fault injection, set through the control socket; each counter counts frames."""

    drop_frames: int = 0  # answer none of the next n frames
    zero_wkc_frames: int = 0  # answer the next n frames as if no slave had served them
    corrupt_frames: int = 0  # answer the next n frames with a damaged datagram index
    delay_s: float = 0.0  # wait this long before every reply


@dataclass
class Line:
    """The slaves in bus order and their plants."""

    drives: list[VirtualDrive]
    plant_params: PlantParams
    period_s: float
    faults: Faults = field(default_factory=Faults)
    frames_seen: int = 0
    process_data_frames: int = 0
    planned_frames: int = 0  # process-data frames served by the compiled cyclic plan

    def __post_init__(self) -> None:
        self._plan: CyclicPlan | None = None  # the compiled cyclic frame, made by the general path
        self.plants = [TwoMassPlant(self.plant_params, self.period_s) for _ in range((len(self.drives) + 1) // 2)]
        for plant in self.plants:
            plant.reset()
        # (motor drive, load drive or None, plant) of each plant, for the cycle
        self._axes = [(self.drives[2 * k], self._load_drive(k), plant) for k, plant in enumerate(self.plants)]
        for n, drive in enumerate(self.drives):
            drive.esc.last = n == len(self.drives) - 1
            drive.esc.power_on()

    # -- frames --------------------------------------------------------------------------

    def process(self, payload: bytes, now_s: float | None = None) -> bytes | None:
        """The EtherCAT payload to send back, or None to drop the frame."""
        frame = bytearray(payload)
        if not self.process_in_place(memoryview(frame), now_s):
            return None
        return bytes(frame[:f.ECAT_HEADER + (int.from_bytes(frame[:2], "little") & 0x07FF)])

    def process_in_place(self, payload: memoryview, now_s: float | None = None) -> bool:
        """Serve the EtherCAT payload in place, as the frame passes the slaves; False to drop it.

        The cyclic frame takes its compiled plan (runtime/virtual/cyclic.py); any other
        frame, or any frame while a fault injection is armed, the general path."""
        now_s = time.monotonic() if now_s is None else now_s
        self.frames_seen += 1
        plan, faults = self._plan, self.faults
        # a frame-changing fault pending takes the general path: the plan injects none
        if plan is not None and plan.matches(payload) and not (
                faults.drop_frames or faults.zero_wkc_frames or faults.corrupt_frames):
            self.process_data_frames += 1
            self.planned_frames += 1
            plan.serve(payload, now_s, self.cycle)
            return True
        datagrams = f.parse_datagrams(payload)
        if faults.drop_frames:
            faults.drop_frames -= 1
            return False
        if any(d.cmd in f.LOGICAL for d in datagrams):
            self._process_data(datagrams, now_s)
            if CyclicPlan.fits(payload):  # for the next frame of this shape
                self._plan = CyclicPlan(payload, datagrams[0], [d.esc for d in self.drives])
        else:
            for drive in self.drives:
                for d in datagrams:
                    serve(drive.esc, d, now_s)
        if faults.zero_wkc_frames:
            faults.zero_wkc_frames -= 1
            for d in datagrams:
                d.wkc = 0
        if faults.corrupt_frames:  # a frame damaged on the wire whose FCS still passed:
            faults.corrupt_frames -= 1  # the master cannot match it to what it sent
            datagrams[0].idx ^= 0xFF
        f.write_back(payload, datagrams)
        return True

    def _process_data(self, datagrams: list[f.Datagram], now_s: float) -> None:
        writes = [d for d in datagrams if d.cmd == f.LRW or d.cmd == f.LWR]
        reads = [d for d in datagrams if d.cmd == f.LRW or d.cmd == f.LRD]
        others = [d for d in datagrams if d.cmd not in f.LOGICAL]
        for drive in self.drives:  # outputs (and any other datagram) as the frame passes
            esc = drive.esc
            for d in writes:
                if esc.logical(2, d.logical_address, d.data, now_s):
                    d.wkc += 2 if d.cmd == f.LRW else 1
            for d in others:
                serve(esc, d, now_s)
        self.process_data_frames += 1
        self.cycle()
        for drive in self.drives:
            esc = drive.esc
            for d in reads:
                if esc.logical(1, d.logical_address, d.data, now_s):
                    d.wkc += 1

    def cycle(self) -> None:
        """The drives' firmware cycle: take outputs, advance the plants one period, give inputs."""
        for drive in self.drives:
            drive.take_outputs()
        for motor, load, plant in self._axes:
            plant.step(motor.torque_command_nm, load.torque_command_nm if load else 0.0)
            motor.give_inputs(plant.motor_position_rad, plant.motor_velocity_rad_s, plant.motor_torque_nm)
            if load:
                load.give_inputs(plant.load_position_rad, plant.load_velocity_rad_s, plant.load_torque_nm)

    def _load_drive(self, k: int) -> VirtualDrive | None:
        return self.drives[2 * k + 1] if 2 * k + 1 < len(self.drives) else None

    def watchdog_due_s(self) -> float | None:
        """The earliest time an armed SM watchdog expires (monotonic s), None if none is armed."""
        due = [d for d in (drive.esc.watchdog_due_s() for drive in self.drives) if d is not None]
        return min(due) if due else None

    def check_watchdogs(self, now_s: float) -> list[int]:
        """Positions (1-based) of the drives whose SM watchdog expired now."""
        return [n + 1 for n, d in enumerate(self.drives) if d.esc.check_watchdog(now_s)]

    def power_cycle(self, position: int) -> None:
        """Switch drive `position` (1-based) off and on again."""
        drive = self.drives[position - 1]
        drive.power_on()
        drive.esc.last = position == len(self.drives)
        drive.esc.power_on()

    def describe(self) -> dict[str, object]:
        plant = self.plants[0]
        return {"drives": [d.describe() for d in self.drives], "frames": self.frames_seen,
                "process_data_frames": self.process_data_frames, "planned_frames": self.planned_frames,
                "motor_position_rad": plant.motor_position_rad, "motor_velocity_rad_s": plant.motor_velocity_rad_s,
                "load_position_rad": plant.load_position_rad, "load_velocity_rad_s": plant.load_velocity_rad_s}


def serve(esc: Esc, d: f.Datagram, now_s: float) -> None:
    """One non-logical datagram passing one slave: address match, access, WKC, ADP."""
    cmd = d.cmd
    if cmd in f.AUTO_INCREMENT:
        addressed = d.adp == 0
        d.adp = (d.adp + 1) & 0xFFFF
    elif cmd in f.CONFIGURED:
        addressed = d.adp == esc.station_address
    elif cmd in f.BROADCAST:
        addressed = True
        d.adp = (d.adp + 1) & 0xFFFF
    else:
        return  # NOP or unknown: passed on unchanged
    if cmd in (f.ARMW, f.FRMW):
        _read_multiple_write(esc, d, addressed, now_s)
    elif addressed:
        _access(esc, d, now_s)


def _access(esc: Esc, d: f.Datagram, now_s: float) -> None:
    cmd, size = d.cmd, len(d.data)
    if cmd in f.READS:
        value = esc.read(d.ado, size)
        if value is None:
            return
        if cmd == f.BRD:  # broadcast read: OR over all slaves
            d.data[:] = bytes(a | b for a, b in zip(d.data, value))
        else:
            d.data[:] = value
        d.wkc += 1
    elif cmd in f.WRITES:
        if esc.write(d.ado, bytes(d.data), now_s):
            d.wkc += 1
    elif cmd in f.READ_WRITES:
        value = esc.read(d.ado, size)
        written = esc.write(d.ado, bytes(d.data), now_s)
        if value is not None:
            d.data[:] = bytes(a | b for a, b in zip(d.data, value)) if cmd == f.BRW else value
        d.wkc += (1 if value is not None else 0) + (2 if written else 0)


def _read_multiple_write(esc: Esc, d: f.Datagram, addressed: bool, now_s: float) -> None:
    """ARMW / FRMW: the addressed slave reads into the datagram, every other slave writes it."""
    if addressed:
        value = esc.read(d.ado, len(d.data))
        if value is not None:
            d.data[:] = value
            d.wkc += 1
    elif esc.write(d.ado, bytes(d.data), now_s):
        d.wkc += 1
