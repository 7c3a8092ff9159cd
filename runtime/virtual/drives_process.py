"""The virtual drives' process: an AF_PACKET socket on one end of a veth pair.

Frames of EtherType 0x88A4 arriving on the interface pass the `Line` and go back out
of the same interface, as the last slave of a real line returns them to the master;
each is served in the receive buffer itself (`Line.process_in_place`), as a frame is
changed passing the slaves, and sent back from it with its length kept. The status
reports each frame's work as wall time and as CPU time (the last 4096 frames).
A Unix datagram socket (`runtime.virtual.control`) answers status requests and takes
fault injection. Between frames the process sleeps in `select` until the next frame,
command or signal, or until the earliest armed SM watchdog is due: idle drives cost
nothing. With `poll_cpu` (for exchange measurements: no wake-up latency) it is pinned to
that CPU and spins on a non-blocking socket around the time each frame is due, from
POLL_LEAD_S before one period after the last frame to POLL_LEAD_S after, and sleeps in
select between: 16.5 % of that core at 1 kHz in the bench (83 % when it spun all the
time), and no whole core, which the kernel would not leave it (`_poll`). The status
reports the longest pause the polling drives saw (`poll_pause_max_us`, at least: a pause
while they wait for a frame with no pace is not seen).
"""

from __future__ import annotations

import json
import os
from array import array
import select
import signal
import socket
import time
from typing import Any

from runtime.config.schema import EthercatDrive, Rig
from runtime.errors import BackendError
from runtime.virtual import control, frames
from runtime.virtual.drive import DriveIdentity, Quirks, VirtualDrive
from runtime.virtual.line import Line

REVISION_BASE = 0x00010000  # revision 1.0 of the first drive, 1.1 of the second, ...
WORK_SAMPLES = 4096  # frames whose processing time the status reports (the last ones)
POLL_LEAD_S = 200e-6  # with poll_cpu: spin from this long before the next frame is due to as long after
POLL_PAUSE_NS = 1_000_000  # with poll_cpu: a gap between two polls longer than this counts as a pause


def build_line(rig: Rig, product_code: int | None = None, complete_access: bool | None = None,
               quirks: Quirks | None = None) -> Line:
    """The line a virtual rig describes: its motor and load drives in bus order.

    `product_code` replaces the rig's (to test that the master refuses a wrong identity);
    `complete_access` replaces the rig's `ethercat.virtual.complete_access`; `quirks`
    make every drive behave like a drive that is not our own (runtime.virtual.drive.Quirks).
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
    drives = [VirtualDrive(_identity(n, role, drive, bus.vendor_id, product_code, ca, serial + n, quirks))
              for n, (role, drive) in enumerate((("motor", bus.motor), ("load", bus.load)))]
    return Line(drives, rig.plant, rig.period_s)


def _identity(n: int, role: str, drive: EthercatDrive, vendor_id: int, product_code: int | None, ca: bool,
              serial: int, quirks: Quirks | None) -> DriveIdentity:
    # SOEM (and other masters) copy the SII of an earlier slave with the same vendor, product
    # and revision instead of reading it (ecx_lookup_prev_sii): so the drives report distinct
    # revisions where the rig does not pin one, and a name per slave only then; a pinned
    # revision gets the product's name, which a copy keeps right
    revision = drive.revision if drive.revision is not None else REVISION_BASE + n
    name = (f"motionbench virtual {role} drive #{serial}" if drive.revision is None
            else "motionbench virtual CST drive")
    return DriveIdentity(name=name, vendor_id=vendor_id,
                         product_code=drive.product_code if product_code is None else product_code,
                         revision=revision, serial=serial,
                         counts_per_rev=drive.encoder_counts_per_rev, rated_torque_nm=drive.rated_torque_nm,
                         velocity_rad_s_per_unit=drive.velocity_rad_s_per_unit, direction=drive.direction,
                         complete_access=ca, quirks=quirks)


class Server:
    """Serves one line on one interface until told to quit."""

    def __init__(self, ifname: str, line: Line, poll_cpu: int | None = None, parent_pid: int | None = None) -> None:
        refuse_a_second_line(ifname)
        self.ifname, self.line, self.poll_cpu = ifname, line, poll_cpu
        self.raw = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(frames.ETHERTYPE_ECAT))
        self.raw.bind((ifname, frames.ETHERTYPE_ECAT))
        path = control.socket_path(ifname)
        if path.exists():
            path.unlink()  # left by drives that died without closing: nothing answers on it
        self.control = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.control.bind(str(path))
        self.path, self.path_inode, self.quit = path, path.stat().st_ino, False
        # drives started for a run end with the process that started them, however it ends
        # (a SIGKILLed runtime included): orphans would answer the next line's frames too
        self.parent = _watch(parent_pid)
        self.watched = [self.control] if self.parent is None else [self.control, self.parent]
        self.wakeups = 0  # times the serving loop woke: idle drives must not wake on their own
        # with poll_cpu: the longest gap between two polls and the gaps over POLL_PAUSE_NS, the
        # time the process was off its CPU (a frame arriving then waits: the master may time out)
        self.poll_pause_max_ns = self.poll_pauses = 0
        self.work_ns, self.frames_timed = array("q", bytes(8 * WORK_SAMPLES)), 0
        self.cpu_ns = array("q", bytes(8 * WORK_SAMPLES))  # the same frames' CPU time (thread_time)
        self.buffer = bytearray(2048)
        self.view = memoryview(self.buffer)
        # a signal's byte wakes select: Python restarts an interrupted select, so a handler
        # that only sets `quit` would otherwise wait for the next frame
        self.wakeup_read, self.wakeup_write = socket.socketpair()
        for end in (self.wakeup_read, self.wakeup_write):
            end.setblocking(False)

    def serve(self) -> None:
        previous = signal.set_wakeup_fd(self.wakeup_write.fileno())
        try:
            self._poll() if self.poll_cpu is not None else self._sleep_between_frames()
        finally:
            signal.set_wakeup_fd(previous)
            self.close()

    def _sleep_between_frames(self) -> None:
        while not self.quit:
            self._wait(None)

    def _wait(self, timeout_s: float | None) -> bool:
        """Sleep in select until a frame, a command, a signal, the earliest armed SM watchdog or
        `timeout_s` (None: no limit); serve what came. Returns whether a frame was served."""
        due = self.line.watchdog_due_s()
        if due is not None:
            until_due = max(0.0, due - time.monotonic())
            timeout_s = until_due if timeout_s is None else min(timeout_s, until_due)
        ready, _, _ = select.select([self.raw, self.wakeup_read, *self.watched], [], [], timeout_s)
        self.wakeups += 1
        try:
            served = self.raw in ready and self._frame()
        except BlockingIOError:  # with poll_cpu the socket does not block: nothing to read after all
            served = False
        if self.control in ready:
            self._command()
        if self.parent is not None and self.parent in ready:
            self.quit = True  # the process that started these drives has gone
        if self.wakeup_read in ready:
            self.wakeup_read.recv(64)
        self.line.check_watchdogs(time.monotonic())
        return served

    def _poll(self) -> None:
        """With `poll_cpu`: spin from POLL_LEAD_S before each frame is due (one period after
        the last) until it came, sleep in select between. A process that spins all the time
        loses its core: at normal priority to every other process there (measured on the
        shared development machine: 1.8 s of 5 s waiting for it), at SCHED_FIFO to the
        kernel's real-time throttling (50 ms of every second, sched_rt_runtime_us); either
        way a frame waits longer than the master's receive timeout: a working-counter miss.
        A pinned process cannot escape a higher-priority process on its core either
        (benchmarks/load.py's stalls): `poll_pauses` counts those pauses."""
        os.sched_setaffinity(0, {self.poll_cpu})
        self.raw.setblocking(False)
        period_s, last_frame_s = self.line.period_s, None
        while not self.quit:
            if last_frame_s is None:
                served = self._wait(None)  # no pace yet: the first frame wakes the drives
            else:
                wake_s = max(last_frame_s + period_s - POLL_LEAD_S, time.monotonic())
                served = self._wait(wake_s - time.monotonic())
                self._pause(0 if served else round((time.monotonic() - wake_s) * 1e9))  # woken late?
                served = served or self._spin_for_frame(last_frame_s + period_s + POLL_LEAD_S)
            last_frame_s = time.monotonic() if served else None

    def _spin_for_frame(self, until_s: float) -> bool:
        """Poll the non-blocking socket until a frame is served or `until_s` (monotonic) passed."""
        clock, last_ns = time.perf_counter_ns, time.perf_counter_ns()
        while time.monotonic() < until_s:
            now_ns = clock()
            self._pause(now_ns - last_ns)
            last_ns = now_ns
            try:
                if self._frame():
                    return True
            except BlockingIOError:
                continue
        return False

    def _pause(self, pause_ns: int) -> None:
        """Count a time the polling drives were off their CPU (between two polls, or woken
        late from their sleep): a frame arriving then waits."""
        self.poll_pause_max_ns = max(self.poll_pause_max_ns, pause_ns)
        self.poll_pauses += pause_ns > POLL_PAUSE_NS

    def _frame(self) -> bool:
        """One frame, served in the receive buffer itself (as it passes the slaves) and sent back;
        whether it was an EtherCAT frame the line served (a dropped one counts: it came)."""
        size = self.raw.recv_into(self.buffer)
        buffer = self.buffer
        if size < frames.ETH_HEADER + frames.ECAT_HEADER or buffer[12] != 0x88 or buffer[13] != 0xA4:
            return False
        # the CPU-time clock (a system call, not the vDSO's) outside the wall-time one: the wall
        # time of the work does not hold the cost of measuring its CPU time
        cpu_ns = time.thread_time_ns()
        start_ns = time.perf_counter_ns()
        try:
            served = self.line.process_in_place(self.view[frames.ETH_HEADER:size], time.monotonic())
        except frames.FrameError:
            return True  # a real line would drop a malformed frame too
        work_ns = time.perf_counter_ns() - start_ns
        at = self.frames_timed % WORK_SAMPLES
        self.cpu_ns[at], self.work_ns[at] = time.thread_time_ns() - cpu_ns, work_ns
        self.frames_timed += 1
        if not served:
            return True
        if self.line.faults.delay_s:
            time.sleep(self.line.faults.delay_s)
        frames.mark_returning(buffer)
        self.raw.send(self.view[:size])  # the frame's length kept, padding and all
        return True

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
        elif cmd == "quick_stop":
            line.drives[int(request["drive"]) - 1].quick_stop_input(bool(request.get("active", True)))
        elif cmd == "power_cycle":
            line.power_cycle(int(request["drive"]))
        elif cmd == "quit":
            self.quit = True
        elif cmd != "status":
            raise ValueError(f"unknown command {cmd!r} (status, drop, zero_wkc, corrupt, delay, fault, "
                             "quick_stop, power_cycle, quit)")
        return {"ok": True, "pid": os.getpid(), "wakeups": self.wakeups, "frame_work_us": self._work_us(),
                "poll_pause_max_us": self.poll_pause_max_ns / 1000.0, "poll_pauses": self.poll_pauses,
                **line.describe()}

    def _work_us(self) -> dict[str, float]:
        """p50 / p99 of the time spent on one frame (parse, slaves, plant, build), last frames:
        wall time, and CPU time (`cpu_p50`, `cpu_p99`: without the time the process waited
        for a core)."""
        count = min(self.frames_timed, WORK_SAMPLES)
        if not count:
            return {"frames": 0}
        wall, cpu = sorted(self.work_ns[:count]), sorted(self.cpu_ns[:count])
        return {"frames": count, "p50": wall[count // 2] / 1000.0, "p99": wall[(99 * count) // 100] / 1000.0,
                "cpu_p50": cpu[count // 2] / 1000.0, "cpu_p99": cpu[(99 * count) // 100] / 1000.0}

    def close(self) -> None:
        self.raw.close()
        self.control.close()
        self.wakeup_read.close()
        self.wakeup_write.close()
        if self.parent is not None:
            self.parent.close()
        try:
            if self.path.stat().st_ino == self.path_inode:  # not the socket of drives started since
                self.path.unlink()
        except FileNotFoundError:
            pass


class _ParentWatch:
    """A pidfd of the parent, for select: readable once the parent has exited."""

    def __init__(self, fd: int) -> None:
        self.fd = fd

    def fileno(self) -> int:
        return self.fd

    def close(self) -> None:
        os.close(self.fd)


def _watch(parent_pid: int | None) -> _ParentWatch | None:
    if parent_pid is None:
        return None
    try:
        return _ParentWatch(os.pidfd_open(parent_pid))
    except ProcessLookupError as exc:
        raise BackendError(f"the process that started the virtual drives (pid {parent_pid}) has already exited") from exc


def refuse_a_second_line(ifname: str) -> None:
    """Two sets of drives on one interface would both answer every frame.

    Raises:
        BackendError: virtual drives already answer on `ifname`, naming their pid.
    """
    try:
        pid = control.request(ifname, "status", timeout_s=0.3).get("pid")
    except BackendError:
        return
    raise BackendError(f"virtual drives already serve {ifname} (pid {pid}): stop them first "
                       f"(kill {pid}), or use them as they are")
