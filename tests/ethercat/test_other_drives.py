"""Drives that are not our own, imitated by the virtual drives (runtime.virtual.drive.Quirks),
against the real pysoem master on the veth pair: a slave that announces complete access
but keeps nothing written by it, a non-default watchdog divider, a drive that holds
quick stop, SDO Information walked by SOEM, and idle drives that sleep."""

from __future__ import annotations

import time

import pytest

from runtime.backends.ethercat import EtherCatBackend
from runtime.errors import BackendError
from tests.ethercat.test_bus import cycles

pytestmark = pytest.mark.root


def test_auto_falls_back_when_complete_access_does_not_take(rig_on_pair, start_drives) -> None:  # noqa: ANN001
    rig = rig_on_pair(complete_access="auto")
    drives = start_drives(rig, "--complete-access-ignored")  # announces CA in its SII, ignores CA writes
    backend = EtherCatBackend(rig)
    backend.open()
    try:
        assert [d["al_state"] for d in drives.request("status")["drives"]] == ["OP", "OP"]
        assert [len(s.output) for s in backend.master.slaves] == [7, 7]
        assert [len(s.input) for s in backend.master.slaves] == [14, 14]
        for axis in ("motor", "load"):
            assert backend.mapping_access[axis] == (  # the drive's power-on mapping read back, then the fallback
                "plain SDO writes (complete access did not take: 0x1600 maps [0x60400010, 0x607A0020], "
                "not [0x60400010, 0x60710010, 0x60B20010, 0x60600008])")
        assert "motor mapped by plain SDO writes" in backend.status().detail
    finally:
        backend.close()


def test_auto_falls_back_when_complete_access_is_refused(rig_on_pair, start_drives) -> None:  # noqa: ANN001
    rig = rig_on_pair(complete_access="auto")
    drives = start_drives(rig, "--complete-access-refused")  # announces CA, aborts CA downloads
    backend = EtherCatBackend(rig)
    backend.open()
    try:
        assert [d["al_state"] for d in drives.request("status")["drives"]] == ["OP", "OP"]
        # SOEM's normal SDO download reads the abort (0x06010000) as success, so it is the
        # read-back that finds the mapping unchanged
        assert backend.mapping_access["motor"] == (
            "plain SDO writes (complete access did not take: 0x1600 maps [0x60400010, 0x607A0020], "
            "not [0x60400010, 0x60710010, 0x60B20010, 0x60600008])")
        assert [len(s.output) for s in backend.master.slaves] == [7, 7]
    finally:
        backend.close()


def test_complete_access_that_works_is_kept(rig_on_pair, start_drives) -> None:  # noqa: ANN001
    rig = rig_on_pair(complete_access="auto")
    start_drives(rig)
    backend = EtherCatBackend(rig)
    backend.open()
    try:
        assert backend.mapping_access == {"motor": "complete access", "load": "complete access"}
    finally:
        backend.close()


def test_complete_access_on_names_the_drive_when_it_does_not_take(rig_on_pair, start_drives) -> None:  # noqa: ANN001
    rig = rig_on_pair(complete_access="on")
    drives = start_drives(rig, "--complete-access-ignored")
    with pytest.raises(BackendError, match=r"motor drive \(motionbench virtual motor drive #1\): the CST mapping "
                                           r"written by complete access did not take .* set the rig's "
                                           r"ethercat.complete_access to 'auto' or 'off'"):
        EtherCatBackend(rig).open()
    assert drives.request("status")["process_data_frames"] == 0


@pytest.mark.parametrize(("divider", "divider_after"), [(0, 2498), (4998, 4998)],
                         ids=["too-fine-for-700ms", "coarser-kept"])
def test_non_default_watchdog_divider(rig_on_pair, start_drives, divider: int, divider_after: int) -> None:  # noqa: ANN001
    # divider 0: 80 ns ticks, at most 5.24 ms; 4998: 200 µs ticks, 700 ms is 3500 of them
    rig = rig_on_pair(sm_watchdog_ms=700.0)
    drives = start_drives(rig, "--watchdog-divider", str(divider))
    backend = EtherCatBackend(rig)
    backend.open()
    try:
        status = drives.request("status")["drives"]
        assert [d["watchdog_divider"] for d in status] == [divider_after] * 2
        assert [d["sm_watchdog_s"] for d in status] == pytest.approx([0.7, 0.7])
        note = ", divider 0x0400 written from 0 to 2498" if divider == 0 else ""
        assert backend.watchdog_setting["load"] == (
            f"700 ms (7000 ticks of 100 µs{note})" if divider == 0 else "700 ms (3500 ticks of 200 µs)")
    finally:
        backend.close()


def test_a_watchdog_time_the_drive_cannot_take_is_refused_naming_it(rig_on_pair, start_drives) -> None:  # noqa: ANN001
    rig = rig_on_pair(sm_watchdog_ms=700.0)
    start_drives(rig, "--watchdog-divider", "0", "--divider-read-only")
    with pytest.raises(BackendError, match=r"motor drive at position 1 \(motionbench virtual motor drive #1\): "
                                           r"sm_watchdog_ms 700.0 cannot be set: the drive's watchdog divider "
                                           r"0x0400 is 0 \(ticks of 0.08 µs, so 8e-05 to 5.2428 ms\)"):
        EtherCatBackend(rig).open()


def test_a_drive_holding_quick_stop_is_brought_back_on_the_next_enable(rig_on_pair, start_drives) -> None:  # noqa: ANN001
    rig = rig_on_pair()
    drives = start_drives(rig, "--quick-stop-option", "6")  # 0x605A = 6: holds quick stop active
    backend = EtherCatBackend(rig)
    backend.open()
    try:
        backend.enable()
        cycles(backend, 10, load_nm=0.02)
        drives.request("quick_stop", drive=2, active=True)  # the drive's quick-stop input
        cycles(backend, 10, load_nm=0.02)
        status = drives.request("status")["drives"]
        assert (status[1]["cia402"], status[1]["torque_command_nm"]) == ("quick stop active", 0.0)
        assert status[0]["cia402"] == "operation enabled"
        drives.request("quick_stop", drive=2, active=False)  # released: the drive holds quick stop
        cycles(backend, 10, load_nm=0.02)
        # the drive's own stop ended the enable: the master holds it there (0x02), never enables it again
        # by itself
        assert drives.request("status")["drives"][1]["cia402"] == "quick stop active"
        backend.enable()  # the operator's enable: 0x00 (transition 12), 0x06, 0x07, 0x0F
        cycles(backend, 10, load_nm=0.02)
        status = drives.request("status")["drives"]
        assert [d["cia402"] for d in status] == ["operation enabled"] * 2 and status[1]["torque_command_nm"] > 0.0
    finally:
        backend.close()


def test_soem_walks_the_object_dictionary_by_sdo_information(rig_on_pair, start_drives) -> None:  # noqa: ANN001
    rig = rig_on_pair()
    start_drives(rig)
    backend = EtherCatBackend(rig)
    backend.open()
    try:
        slaves = backend.master.slaves
        assert [s.name for s in slaves] == ["motionbench virtual motor drive #1", "motionbench virtual load drive #2"]
        assert [s.rev for s in slaves] == [0x00010000, 0x00010001]  # distinct: SOEM reads each SII
        objects = {obj.index: obj for obj in slaves[0].od}  # get OD list + object descriptions (ecx_readODlist)
        assert objects[0x6040].name == b"Controlword" and objects[0x6040].data_type == 0x0006  # UINT16
        assert objects[0x6071].name == b"Target torque" and objects[0x6071].data_type == 0x0003  # INT16
        mapping = objects[0x1A00]
        assert mapping.object_code == 8 and len(mapping.entries) == 9  # ARRAY, sub 0..8 (ecx_readOE)
        assert mapping.entries[1].bit_length == 32 and mapping.entries[1].data_type == 0x0007
        assert objects[0x6041].obj_access & 0x0080 and objects[0x6041].bit_length == 16  # VAR: TxPDO mappable
    finally:
        backend.close()


def test_idle_drives_sleep_until_a_frame_comes(rig_on_pair, start_drives) -> None:  # noqa: ANN001
    drives = start_drives(rig_on_pair())
    before = drives.request("status")["wakeups"]
    time.sleep(0.5)  # no master: nothing to do
    after = drives.request("status")["wakeups"]
    assert after - before <= 2  # the status requests themselves; a 1 ms poll would show ~500
