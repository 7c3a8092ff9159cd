"""End to end over a veth pair: the real pysoem master (EtherCatBackend) against the
virtual drives in their own process. Needs root for the veth pair and raw sockets."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from collections.abc import Callable

import pytest

from runtime.backends.base import Sensors
from runtime.backends.ethercat import EtherCatBackend
from runtime.config.schema import Rig
from runtime.errors import BackendError
from runtime.virtual import control, veth

pytestmark = pytest.mark.root


def cycles(backend: EtherCatBackend, n: int, motor_nm: float = 0.0, load_nm: float = 0.0) -> Sensors:
    """Run n process-data cycles (as fast as the bus answers) and return the last sensors;
    `between_cycles` after each, as the loop calls it."""
    sensors = Sensors()
    for _ in range(n):
        backend.read(sensors)
        backend.write(motor_nm, load_nm)
        backend.between_cycles()
    backend.read(sensors)
    return sensors


def _opened_bus(rig_on_pair: Callable[..., Rig], start_drives, sm_watchdog_ms: float):  # noqa: ANN001, ANN202
    rig = rig_on_pair(sm_watchdog_ms=sm_watchdog_ms)
    drives = start_drives(rig)
    backend = EtherCatBackend(rig)
    backend.open()
    yield backend, drives
    backend.close()


@pytest.fixture
def bus(rig_on_pair: Callable[..., Rig], start_drives):  # noqa: ANN001, ANN201
    """Virtual drives and an opened backend; yields (backend, drives). The SM watchdog is 1 s,
    as in ethercat-virtual.yaml: the test process runs at normal priority and a shared machine
    can hold it for 100 ms, which must not trip tests of something else."""
    yield from _opened_bus(rig_on_pair, start_drives, 1000.0)


@pytest.fixture
def strict_bus(rig_on_pair: Callable[..., Rig], start_drives):  # noqa: ANN001, ANN201
    """As `bus`, with the real bench's 100 ms SM watchdog."""
    yield from _opened_bus(rig_on_pair, start_drives, 100.0)


@pytest.mark.parametrize("drives_announce_ca", [True, False], ids=["complete-access", "no-complete-access"])
@pytest.mark.parametrize("rig_ca", ["auto", "off"])
def test_two_drives_mapped_to_op(rig_on_pair, start_drives, drives_announce_ca: bool, rig_ca: str) -> None:  # noqa: ANN001
    # 700 ms: not the ESC's 100 ms default, so the check below sees 0x0420 written, and long
    # enough that the status request after open() finds the drives still in OP on a busy machine
    rig = rig_on_pair(complete_access=rig_ca, sm_watchdog_ms=700.0)
    drives = start_drives(rig, *([] if drives_announce_ca else ["--no-complete-access"]))
    backend = EtherCatBackend(rig)
    backend.open()
    try:
        status = drives.request("status")
        assert [d["al_state"] for d in status["drives"]] == ["OP", "OP"]
        assert [d["station_address"] for d in status["drives"]] == [0x1001, 0x1002]
        assert backend.expected_wkc == 6  # 2 drives x (2 for outputs + 1 for inputs)
        slaves = backend.master.slaves
        assert [(s.man, s.id) for s in slaves] == [(0xFB, 0x61500000)] * 2
        assert [len(s.output) for s in slaves] == [7, 7] and [len(s.input) for s in slaves] == [14, 14]
        assert [d["sm_watchdog_s"] for d in status["drives"]] == pytest.approx([0.7, 0.7])  # 0x0420 set
    finally:
        backend.close()
    assert [d["al_state"] for d in drives.request("status")["drives"]] == ["INIT", "INIT"]


def test_wrong_identity_is_refused(rig_on_pair, start_drives) -> None:  # noqa: ANN001
    rig = rig_on_pair()
    drives = start_drives(rig, "--product-code", "0x00001234")
    backend = EtherCatBackend(rig)
    with pytest.raises(BackendError, match=r"wrong drives .* product 0x00001234, revision 0x00010000; the rig expects vendor "
                                            r"0x000000FB, product 0x61500000"):
        backend.open()
    status = drives.request("status")
    assert [d["al_state"] for d in status["drives"]] == ["INIT", "INIT"]  # sent back to INIT, never mapped
    assert status["process_data_frames"] == 0


def test_distributed_clocks_are_refused_when_no_drive_has_them(rig_on_pair, start_drives) -> None:  # noqa: ANN001
    rig = rig_on_pair(distributed_clocks=True)
    drives = start_drives(rig)
    with pytest.raises(BackendError, match="distributed_clocks is on, but no drive on .* supports"):
        EtherCatBackend(rig).open()
    assert drives.request("status")["process_data_frames"] == 0


def test_enable_sequence_and_torque_moves_the_shaft(bus) -> None:  # noqa: ANN001
    backend, drives = bus
    s = cycles(backend, 5, motor_nm=0.05)
    assert s.motor_velocity_rad_s == 0.0  # not enabled: zero torque written
    backend.enable()
    s = cycles(backend, 3, motor_nm=0.05)
    assert [d["cia402"] for d in drives.request("status")["drives"]] == ["operation enabled"] * 2
    s = cycles(backend, 200, motor_nm=0.05)
    # rigid-body estimate: 0.05 N*m over (Im + Il) for ~0.2 s, less the lag and friction
    assert 5.0 < s.motor_velocity_rad_s < 8.5
    assert s.motor_position_rad > 0.3 and s.bus_ok and s.drive_fault_code == 0
    assert s.motor_torque_nm == pytest.approx(0.05, abs=2e-4)  # 0x6077 per mille of 0.17 N*m
    for bad in (math.nan, math.inf, -math.inf):  # refused before anything is sent
        for torques in ((bad, 0.0), (0.0, bad)):
            with pytest.raises(BackendError, match="not finite"):
                backend.write(*torques)
    assert backend.cycles == 208
    work = drives.request("status")["frame_work_us"]  # what bench_ethercat.py reports of the drives
    assert work["frames"] >= 208 and 0.0 < work["p50"] <= work["p99"] and 0.0 < work["cpu_p50"] <= work["cpu_p99"]


def test_one_missed_working_counter_is_held_several_trip(bus) -> None:  # noqa: ANN001
    backend, drives = bus
    backend.enable()
    before = cycles(backend, 50, motor_nm=0.02)
    drives.request("drop", frames=1)
    held = cycles(backend, 1, motor_nm=0.02)
    assert held.bus_misses_in_row == 1 and not held.bus_ok  # shown: the supervisor holds the torques
    assert held.motor_position_rad == before.motor_position_rad  # inputs held, not made up
    after = cycles(backend, 5, motor_nm=0.02)
    assert after.bus_misses_in_row == 0 and after.bus_ok
    drives.request("corrupt", frames=1)
    corrupt = cycles(backend, 1, motor_nm=0.02)
    assert corrupt.bus_misses_in_row == 1 and not corrupt.bus_ok  # unmatched reply: a miss, held
    cycles(backend, 2, motor_nm=0.02)
    drives.request("zero_wkc", frames=3)
    lost = cycles(backend, 3, motor_nm=0.02)
    assert lost.bus_misses_in_row == 3 and not lost.bus_ok
    assert "working counter 0 instead of 6 for 3 cycles in a row" in backend.status().detail
    cycles(backend, 20, motor_nm=0.02)
    backend.enable()  # ignored: never re-enabled after a bus error
    cycles(backend, 5, motor_nm=0.02)
    assert [d["torque_command_nm"] for d in drives.request("status")["drives"]] == [0.0, 0.0]


def test_drive_fault_shown_in_words_and_reset_only_on_request(bus) -> None:  # noqa: ANN001
    backend, drives = bus
    backend.enable()
    cycles(backend, 10, motor_nm=0.02)
    drives.request("fault", drive=2, code=0x2310)
    s = cycles(backend, 50, motor_nm=0.02)
    assert (s.drive_fault_code, s.load_drive_fault_code) == (0, 0x2310)  # per axis
    assert "load: fault, error 0x2310 overcurrent" in backend.status().detail
    assert drives.request("status")["drives"][1]["cia402"] == "fault"  # 50 cycles: no automatic reset
    backend.reset_faults()
    s = cycles(backend, 10)
    assert s.load_drive_fault_code == 0
    status = drives.request("status")["drives"]
    assert status[1]["cia402"] == "ready to switch on" and status[1]["torque_command_nm"] == 0.0  # shut down, not re-enabled
    backend.enable()
    cycles(backend, 5)
    assert drives.request("status")["drives"][1]["cia402"] == "operation enabled"


def test_sm_watchdog_after_the_master_stops(strict_bus) -> None:  # noqa: ANN001
    backend, drives = strict_bus
    backend.enable()
    cycles(backend, 20, motor_nm=0.05)
    time.sleep(0.3)  # the master stops sending: 3 watchdog times
    status = drives.request("status")["drives"]
    assert [(d["al_state"], d["al_error"], d["al_status_code"]) for d in status] == [("SAFE-OP", True, 0x1B)] * 2
    assert [d["torque_command_nm"] for d in status] == [0.0, 0.0]
    s = cycles(backend, 100, motor_nm=0.05)  # the master resumes: the state read finds SAFE-OP
    assert not s.bus_ok and s.drive_fault_code == 0x8250
    assert "drive left OP" in backend.status().detail and "0x8250 RPDO timeout" in backend.status().detail
    assert [d["al_state"] for d in drives.request("status")["drives"]] == ["SAFE-OP", "SAFE-OP"]  # no re-OP


def test_drive_power_cycle_loses_the_bus(bus) -> None:  # noqa: ANN001
    backend, drives = bus
    backend.enable()
    cycles(backend, 20, motor_nm=0.02)
    drives.request("power_cycle", drive=2)
    s = cycles(backend, 5, motor_nm=0.02)
    assert not s.bus_ok and s.bus_misses_in_row >= 3  # the load drive lost its FMMUs: WKC 3, not 6
    status = drives.request("status")["drives"]
    assert (status[1]["al_state"], status[1]["station_address"]) == ("INIT", 0)
    assert status[0]["torque_command_nm"] == 0.0  # the other drive is shut down too


def test_late_replies_count_as_misses(bus) -> None:  # noqa: ANN001
    backend, drives = bus
    backend.enable()
    cycles(backend, 10, motor_nm=0.02)
    # 30 ms: well past the rig's 5 ms receive timeout, and past SOEM's socket timeout, which Linux
    # rounds up from 1 us to one jiffy (up to 4 ms): a reply 3 ms late is still caught
    drives.request("delay", us=30000)
    late = cycles(backend, 1, motor_nm=0.02)
    assert late.bus_misses_in_row == 1 and not late.bus_ok
    late = cycles(backend, 2, motor_nm=0.02)
    assert not late.bus_ok and "working counter" in backend.status().detail
    drives.request("delay", us=0)


def test_cli_creates_serves_and_removes_its_pair() -> None:
    reason = veth.unavailable_reason()
    if reason:
        pytest.skip(f"needs a veth pair: {reason}")
    master, drives = f"mbc{os.getpid() % 10000}m", f"mbc{os.getpid() % 10000}d"
    process = subprocess.Popen([sys.executable, "-m", "runtime", "virtual-drives", "--ifname", drives,
                                "--rig", "ethercat-virtual", "--create-veth", master])
    try:
        deadline = time.monotonic() + 10.0
        while not control.running(drives):
            assert process.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        assert veth.exists(master) and veth.exists(drives)
        assert [d["al_state"] for d in control.request(drives, "status")["drives"]] == ["INIT", "INIT"]
        control.request(drives, "quit")
        assert process.wait(5.0) == 0
    finally:
        if process.poll() is None:
            process.terminate()
            process.wait(5.0)
    assert not veth.exists(master)
