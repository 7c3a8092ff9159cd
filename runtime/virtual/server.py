"""The virtual drives' process: an AF_PACKET socket on one end of a veth pair.

Frames of EtherType 0x88A4 arriving on the interface pass the `Line` and go back out
of the same interface, as the last slave of a real line returns them to the master.
A Unix datagram socket (`runtime.virtual.control`) answers status requests and takes
fault injection. The SM watchdogs are checked every millisecond.
"""

from __future__ import annotations

import json
import os
import select
import socket
import time
from typing import Any

from runtime.backends.pdo import Scaling
from runtime.config.schema import EthercatDrive, Rig
from runtime.errors import BackendError
from runtime.virtual import control, frames
from runtime.virtual.drive import DriveIdentity, VirtualDrive
from runtime.virtual.line import Line

POLL_S = 0.001  # watchdog and control-socket granularity


def build_line(rig: Rig, product_code: int | None = None, complete_access: bool | None = None) -> Line:
    """The line a virtual rig describes: its motor and load drives in bus order.

    `product_code` replaces the rig's (to test that the master refuses a wrong identity);
    `complete_access` replaces the rig's `ethercat.virtual.complete_access`.
    """
    bus = rig.ethercat
    if bus is None:
        raise BackendError(f"rig {rig.name!r} has no 'ethercat' section; virtual drives need one")
    virtual = bus.virtual
    ca = complete_access if complete_access is not None else (virtual.complete_access if virtual else True)
    serial = virtual.serial_base if virtual else 1
    if (bus.motor.position, bus.load.position) != (1, 2):
        raise BackendError(f"rig {rig.name!r}: the virtual line has the motor drive at position 1 and the load "
                           f"drive at 2, the rig has {bus.motor.position} and {bus.load.position}")
    drives = [VirtualDrive(_identity(role, drive, bus.vendor_id, product_code, ca, serial + n))
              for n, (role, drive) in enumerate((("motor", bus.motor), ("load", bus.load)))]
    return Line(drives, rig.plant, rig.period_s)


def _identity(role: str, drive: EthercatDrive, vendor_id: int, product_code: int | None, ca: bool,
              serial: int) -> DriveIdentity:
    scaling = Scaling(drive.encoder_counts_per_rev, drive.rated_torque_nm, drive.velocity_rad_s_per_unit,
                      drive.direction)
    return DriveIdentity(name=f"motionbench virtual {role} drive", vendor_id=vendor_id,
                         product_code=drive.product_code if product_code is None else product_code,
                         revision=drive.revision or 0x00010000, serial=serial, scaling=scaling,
                         complete_access=ca)


class Server:
    """Serves one line on one interface until told to quit."""

    def __init__(self, ifname: str, line: Line) -> None:
        self.ifname, self.line = ifname, line
        self.raw = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(frames.ETHERTYPE_ECAT))
        self.raw.bind((ifname, frames.ETHERTYPE_ECAT))
        path = control.socket_path(ifname)
        if path.exists():
            path.unlink()
        self.control = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.control.bind(str(path))
        self.path, self.quit = path, False
        self.buffer = bytearray(2048)

    def serve(self) -> None:
        try:
            while not self.quit:
                ready, _, _ = select.select([self.raw, self.control], [], [], POLL_S)
                if self.raw in ready:
                    self._frame()
                if self.control in ready:
                    self._command()
                self.line.check_watchdogs(time.monotonic())
        finally:
            self.close()

    def _frame(self) -> None:
        size = self.raw.recv_into(self.buffer)
        frame = bytes(self.buffer[:size])
        if size < frames.ETH_HEADER + frames.ECAT_HEADER or frame[12:14] != b"\x88\xa4":
            return
        try:
            reply = self.line.process(frame[frames.ETH_HEADER:], time.monotonic())
        except frames.FrameError:
            return  # a real line would drop a malformed frame too
        if reply is None:
            return
        if self.line.faults.delay_s:
            time.sleep(self.line.faults.delay_s)
        padding = frame[frames.ETH_HEADER + len(reply):]  # keep the frame's length
        self.raw.send(frames.reply_ethernet_header(frame) + reply + padding)

    def _command(self) -> None:
        data, sender = self.control.recvfrom(65536)
        try:
            reply = self.execute(json.loads(data))
        except (ValueError, KeyError, IndexError, TypeError) as exc:
            reply = {"error": f"bad command {data[:200]!r}: {exc}"}
        if sender:
            self.control.sendto(json.dumps(reply).encode(), sender)

    def execute(self, request: dict[str, Any]) -> dict[str, Any]:
        """Run one control command; returns the line's status after it."""
        line, cmd = self.line, request["cmd"]
        if cmd == "drop":
            line.faults.drop_frames = int(request["frames"])
        elif cmd == "zero_wkc":
            line.faults.zero_wkc_frames = int(request["frames"])
        elif cmd == "corrupt":
            line.faults.corrupt_frames = int(request["frames"])
        elif cmd == "delay":
            line.faults.delay_s = float(request["us"]) * 1e-6
        elif cmd == "fault":
            line.drives[int(request["drive"]) - 1].raise_fault(int(request["code"]))
        elif cmd == "power_cycle":
            line.power_cycle(int(request["drive"]))
        elif cmd == "quit":
            self.quit = True
        elif cmd != "status":
            raise ValueError(f"unknown command {cmd!r} (status, drop, zero_wkc, corrupt, delay, fault, power_cycle, quit)")
        return {"ok": True, "pid": os.getpid(), **line.describe()}

    def close(self) -> None:
        self.raw.close()
        self.control.close()
        if self.path.exists():
            self.path.unlink()
