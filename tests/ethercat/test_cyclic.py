"""The compiled cyclic frame of the virtual line and the master's exchange, byte for byte.

The line serves the master's process-data frame by a plan made once per frame shape and
SM/FMMU configuration (runtime/virtual/cyclic.py), in the frame's own buffer; the master
packs both drives in one compiled function (`ethercat_axis.build_exchange`). Both must give exactly the
bytes the general paths give, and drop the plan whenever the general path would differ.
"""

from __future__ import annotations

import struct

import pytest

from runtime.backends.ethercat_axis import DriveAxis, build_exchange
from runtime.backends.pdo import Scaling
from runtime.config.load import load_rig
from runtime.virtual import frames as f
from runtime.virtual.line import Line
from runtime.virtual.drives_process import build_line

CST_RX = (0x60400010, 0x60710010, 0x60B20010, 0x60600008)
CST_TX = (0x60410010, 0x60640020, 0x606C0020, 0x60770010, 0x603F0010)
SHUTDOWN_OUTPUTS = bytes([0x06, 0x00, 0x00, 0x00, 0x00, 0x00, 0x0A])  # 0x6040 = 6, torque 0, mode 10


def line_at_op() -> Line:
    """The two-drive virtual line in OP with the CST mapping, as SOEM's bring-up leaves it:
    outputs at logical 0 (7 bytes per drive), inputs at logical 14 (14 bytes per drive)."""
    rig, _, _ = load_rig("ethercat-virtual")
    line = build_line(rig)
    for position, drive in enumerate(line.drives):
        for index, entries in ((0x1600, CST_RX), (0x1A00, CST_TX)):
            obj = drive.od.objects[index]
            for sub, entry in enumerate(entries, start=1):
                obj[sub].value = entry
            obj[0].value = len(entries)
        drive.od.mapping_version += 1
        esc = drive.esc
        esc.write(0x0810, struct.pack("<HHBBBB", 0x1100, 7, 0x64, 0, 1, 0), 0.0)
        esc.write(0x0818, struct.pack("<HHBBBB", 0x1180, 14, 0x20, 0, 1, 0), 0.0)
        esc.write(0x0600, struct.pack("<IHBBHBBB", 7 * position, 7, 0, 7, 0x1100, 0, 2, 1), 0.0)
        esc.write(0x0610, struct.pack("<IHBBHBBB", 14 + 14 * position, 14, 0, 7, 0x1180, 0, 1, 1), 0.0)
        struct.pack_into("<H", esc.mem, 0x0130, 0x08)  # OP
    return line


def lrw(idx: int, cmd: int = f.LRW) -> bytes:
    return f.build_payload([f.Datagram(cmd, idx, 0, 0, bytearray(SHUTDOWN_OUTPUTS * 2 + bytes(28)))])


# a reply: outputs as sent, then each drive's TxPDO as it is after this frame's outputs
# (the drives' cycle runs between the two): statusword 0x0221, ready to switch on + remote,
# after the shutdown command; at rest, no fault; working counter 2 drives x (2 for the
# write FMMU + 1 for the read FMMU)
READY_INPUTS = bytes([0x21, 0x02]) + bytes(12)


def test_the_planned_frame_is_the_general_path_byte_for_byte() -> None:
    line = line_at_op()
    first = line.process(lrw(1), 0.0)
    assert line.planned_frames == 0
    assert first == lrw(1)[:12] + SHUTDOWN_OUTPUTS * 2 + READY_INPUTS * 2 + bytes([6, 0])
    second = line.process(lrw(2), 0.001)
    assert line.planned_frames == 1
    assert second == lrw(2)[:12] + SHUTDOWN_OUTPUTS * 2 + READY_INPUTS * 2 + bytes([6, 0])
    general = line_at_op()  # the same two frames on a line whose plan is made again every time
    general.process(lrw(1), 0.0)
    general._plan = None
    assert general.process(lrw(2), 0.001) == second and general.planned_frames == 0


def test_in_place_keeps_the_padding_and_marks_the_returning_frame() -> None:
    line = line_at_op()
    line.process(lrw(1), 0.0)
    frame = bytearray(bytes([0xFF] * 6) + bytes([0x01] * 6) + b"\x88\xa4" + lrw(2) + bytes(6))
    assert line.process_in_place(memoryview(frame)[f.ETH_HEADER:], 0.001)
    f.mark_returning(frame)
    assert frame[:14] == bytes([0xFF] * 6) + bytes([0x03] + [0x01] * 5) + b"\x88\xa4"
    assert frame[14 + 12 + 14:14 + 12 + 42 + 2] == READY_INPUTS * 2 + bytes([6, 0])
    assert frame[-6:] == bytes(6) and line.planned_frames == 1


def test_a_fault_armed_after_the_plan_is_still_injected() -> None:
    line = line_at_op()
    line.process(lrw(1), 0.0)
    line.faults.zero_wkc_frames = 1
    assert line.process(lrw(2), 0.001)[-2:] == bytes([0, 0])
    assert line.process(lrw(3), 0.002)[-2:] == bytes([6, 0]) and line.planned_frames == 1
    line.faults.drop_frames = 1
    assert line.process(lrw(4), 0.003) is None


def test_a_new_fmmu_configuration_drops_the_plan() -> None:
    line = line_at_op()
    line.process(lrw(1), 0.0)
    line.drives[1].esc.write(0x060C, bytes([0]), 0.0)  # the load drive's write FMMU deactivated
    reply = line.process(lrw(2), 0.001)
    assert reply[-2:] == bytes([4, 0])  # motor 3, load 1 (its read FMMU only)
    assert line.planned_frames == 0


@pytest.mark.parametrize("cut", [2, 9, 40])
def test_a_short_frame_after_the_plan_is_refused_as_malformed(cut: int) -> None:
    line = line_at_op()
    line.process(lrw(1), 0.0)
    with pytest.raises(f.FrameError):
        line.process(lrw(2)[:cut], 0.001)
    assert line.process(lrw(3), 0.002)[-2:] == bytes([6, 0]) and line.planned_frames == 1


def test_another_frame_shape_takes_the_general_path() -> None:
    line = line_at_op()
    line.process(lrw(1), 0.0)
    reply = line.process(lrw(2, f.LRD), 0.001)
    assert reply[-2:] == bytes([2, 0]) and line.planned_frames == 0  # an LRD counts the read FMMUs only


# -- the master's side --------------------------------------------------------------------


class Wire:
    """The calls `exchange` makes, recorded: what pysoem would copy out and hand back."""

    def __init__(self, motor_inputs: bytes, load_inputs: bytes, wkc: int) -> None:
        self.outputs: dict[str, bytes] = {}
        self.io = (lambda data: self.outputs.__setitem__("motor", data),
                   lambda data: self.outputs.__setitem__("load", data), lambda: None, lambda timeout_us: wkc,
                   lambda: motor_inputs, lambda: load_inputs, 1000)


def enabled_axis(name: str) -> DriveAxis:
    axis = DriveAxis(name, Scaling(20000, 0.17, 1e-4))
    axis.enabled = True
    axis.take_inputs(bytes([0x37, 0x02]) + bytes(12))  # operation enabled
    return axis


def test_exchange_packs_the_literal_rxpdos() -> None:
    motor, load = enabled_axis("motor"), DriveAxis("load", Scaling(20000, 0.17, 1e-4, direction=-1))
    wire = Wire(bytes([0x37, 0x02, 0x10, 0x27, 0, 0, 0xF6, 0xFF, 0xFF, 0xFF, 0x64, 0x00, 0, 0]),
                bytes([0x50, 0x02]) + bytes(12), wkc=6)
    assert build_exchange(wire.io, motor, load, 6)(0.1, 0.05) == 6
    # motor: enable operation, 0.1 / 0.17 N*m = 588 per mille = 0x024C; load not enabled: shutdown, torque 0
    assert wire.outputs == {"motor": bytes([0x0F, 0x00, 0x4C, 0x02, 0x00, 0x00, 0x0A]), "load": SHUTDOWN_OUTPUTS}
    assert motor.position_rad == pytest.approx(10000 * 2 * 3.141592653589793 / 20000)
    assert (motor.velocity_rad_s, motor.torque_nm) == (pytest.approx(-10e-4), pytest.approx(0.017))
    build_exchange(wire.io, motor, load, 6)(1e6, 0.0)
    assert wire.outputs["motor"] == bytes([0x0F, 0x00, 0xFF, 0x7F, 0x00, 0x00, 0x0A])  # saturated to INT16
    build_exchange(wire.io, motor, load, 6)(-1e6, 0.0)
    assert wire.outputs["motor"] == bytes([0x0F, 0x00, 0x00, 0x80, 0x00, 0x00, 0x0A])


def test_exchange_with_a_wrong_working_counter_keeps_the_last_inputs() -> None:
    motor, load = enabled_axis("motor"), enabled_axis("load")
    wire = Wire(bytes([0x38, 0x02]) + bytes(10) + bytes([0x10, 0x23]), bytes([0x38, 0x02]) + bytes(12), wkc=4)
    assert build_exchange(wire.io, motor, load, 6)(0.1, 0.1) == 4
    assert (motor.statusword, motor.fault_code, motor.enabled) == (0x0237, 0, True)


def test_a_fault_ends_the_enable_and_a_new_enable_waits_for_the_reset() -> None:
    motor, load = enabled_axis("motor"), enabled_axis("load")
    wire = Wire(bytes([0x38, 0x02]) + bytes(10) + bytes([0x10, 0x23]), bytes([0x37, 0x02]) + bytes(12), wkc=6)
    build_exchange(wire.io, motor, load, 6)(0.1, 0.1)
    assert (motor.fault_code, motor.enabled) == (0x2310, False)
    motor.enabled = True  # the loop enables again without a reset: still no torque, disable voltage
    build_exchange(wire.io, motor, load, 6)(0.1, 0.1)
    assert not motor.enabled and wire.outputs["motor"] == bytes([0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x0A])


def test_built_exchange_sends_what_the_axes_methods_send() -> None:
    """The exchange's inline arithmetic (the unit factors as literals) against `DriveAxis.outputs`,
    over torques across the range, both signs and directions, saturation included."""
    motor, load = enabled_axis("motor"), DriveAxis("load", Scaling(20000, 0.17, 1e-4, direction=-1))
    load.enabled = True
    load.take_inputs(bytes([0x37, 0x02]) + bytes(12))
    wire = Wire(bytes([0x37, 0x02]) + bytes(12), bytes([0x37, 0x02]) + bytes(12), wkc=6)
    run = build_exchange(wire.io, motor, load, 6)
    torques_nm = [step * 0.00061 for step in range(-400, 401)] + [-12.0, -5.571, 5.571, 12.0]  # ±5.57: INT16
    for torque_nm in torques_nm:
        run(torque_nm, -0.7 * torque_nm)
        assert wire.outputs == {"motor": motor.outputs(torque_nm), "load": load.outputs(-0.7 * torque_nm)}, torque_nm
