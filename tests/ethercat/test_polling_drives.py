"""The virtual drives' polling mode (`--poll-cpu N`, for exchange measurements).

A process that spins on a core all the time loses it: at normal priority to every other
process there, at SCHED_FIFO to the kernel's real-time throttling (50 ms of each second);
either way frames wait past the master's receive timeout and the master counts
working-counter misses. So the polling drives keep the drives' real-time priority and
spin only around the time each frame is due, sleeping in select between.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from runtime.backends.base import Sensors
from runtime.backends.ethercat import EtherCatBackend


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_polling_drives_keep_real_time_priority_and_serve_a_master(rig_on_pair, start_drives) -> None:  # noqa: ANN001
    cpu = min(os.sched_getaffinity(0))
    drives = start_drives(rig_on_pair(), "--poll-cpu", str(cpu))
    pid = drives.process.pid
    assert os.sched_getaffinity(pid) == {cpu}
    assert os.sched_getscheduler(pid) == os.SCHED_FIFO  # as the sleeping drives: an ESC answers in hardware
    backend = EtherCatBackend(rig_on_pair())
    backend.open()
    try:
        backend.enable()
        for _ in range(200):
            backend.write(0.01, 0.0)
            time.sleep(0.001)  # the pace the drives expect their frames at
        sensors = Sensors()
        backend.read(sensors)
        status = drives.request("status")
    finally:
        backend.close()
    assert backend.cycles == 200 and backend.misses_total < 200
    assert status["planned_frames"] >= 200 - backend.misses_total
    assert 0.0 < status["poll_pause_max_us"]  # the longest time the process was off its core while polling
    assert status["wakeups"] > 0  # it slept in select between frames


def test_idle_polling_drives_do_not_spin(rig_on_pair, start_drives) -> None:  # noqa: ANN001
    drives = start_drives(rig_on_pair(), "--poll-cpu", str(min(os.sched_getaffinity(0))))
    drives.request("status")
    # one thread: OpenBLAS's worker spun ~0.1 s after the plant's start-up algebra (a CI failure)
    assert os.listdir(f"/proc/{drives.process.pid}/task") == [str(drives.process.pid)]
    before = _cpu_s(drives.process.pid)
    time.sleep(0.5)  # no master: no frame is due, nothing to poll for
    assert _cpu_s(drives.process.pid) - before < 0.1  # a spinner takes the 0.5 s it gets
