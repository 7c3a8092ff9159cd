"""The CiA 402 state machine, both sides, transition by transition with literal words.

The device side (runtime/virtual/statemachine.py) and the master side
(runtime/backends/cia402.py) are written apart; each is checked here against the
standard's table (CiA 402-2 / IEC 61800-7-201, "state machine transitions" and
"device control commands"), not against the other.
"""

from __future__ import annotations

import pytest

from runtime.backends import cia402
from runtime.backends.cia402 import DriveState as S
from runtime.backends.ethercat_axis import DriveAxis
from runtime.backends.pdo import Scaling, TxPdo, pack_tx, unpack_rx
from runtime.virtual import statemachine as sm

# the device's statuswords as they appear on the wire (bit 9 remote set)
SOD, RTSO, SO, OE, QSA, FAULT = 0x0240, 0x0221, 0x0233, 0x0237, 0x0217, 0x0208


@pytest.mark.parametrize(("statusword", "state"), [
    (0x0000, S.NOT_READY_TO_SWITCH_ON), (0x0250, S.SWITCH_ON_DISABLED), (0x0231, S.READY_TO_SWITCH_ON),
    (0x0233, S.SWITCHED_ON), (0x0237, S.OPERATION_ENABLED), (0x0217, S.QUICK_STOP_ACTIVE),
    (0x021F, S.FAULT_REACTION_ACTIVE), (0x0218, S.FAULT), (0x0208, S.FAULT),
    (0x0070, S.SWITCH_ON_DISABLED), (0x0007, S.QUICK_STOP_ACTIVE), (0x0027, S.OPERATION_ENABLED)])
def test_master_decodes_the_state_coding_table(statusword: int, state: S) -> None:
    assert cia402.decode_state(statusword) is state


@pytest.mark.parametrize(("state", "statusword"), [
    (sm.NOT_READY, 0x0000), (sm.SWITCH_ON_DISABLED, 0x0040), (sm.READY, 0x0021), (sm.SWITCHED_ON, 0x0033),
    (sm.OPERATION_ENABLED, 0x0037), (sm.QUICK_STOP_ACTIVE, 0x0017), (sm.FAULT_REACTION_ACTIVE, 0x000F),
    (sm.FAULT, 0x0008)])
def test_device_statuswords_follow_the_state_coding_table(state: str, statusword: int) -> None:
    assert sm.STATUSWORD[state] == statusword
    assert cia402.decode_state(statusword | sm.REMOTE).value == state  # and the master reads them so


# (transition, state before, controlword, state after), the device side
DEVICE_TRANSITIONS = [
    (2, sm.SWITCH_ON_DISABLED, 0x0006, sm.READY),
    (2, sm.SWITCH_ON_DISABLED, 0x000E, sm.READY),  # bit 3 is "x" in shutdown
    (3, sm.READY, 0x0007, sm.SWITCHED_ON),
    ("3+4", sm.READY, 0x000F, sm.OPERATION_ENABLED),
    (4, sm.SWITCHED_ON, 0x000F, sm.OPERATION_ENABLED),
    (5, sm.OPERATION_ENABLED, 0x0007, sm.SWITCHED_ON),
    (6, sm.SWITCHED_ON, 0x0006, sm.READY),
    (7, sm.READY, 0x0000, sm.SWITCH_ON_DISABLED),
    (7, sm.READY, 0x0002, sm.SWITCH_ON_DISABLED),
    (8, sm.OPERATION_ENABLED, 0x0006, sm.READY),
    (9, sm.OPERATION_ENABLED, 0x0000, sm.SWITCH_ON_DISABLED),
    (9, sm.OPERATION_ENABLED, 0x000D, sm.SWITCH_ON_DISABLED),  # bit 1 low: disable voltage whatever else
    (10, sm.SWITCHED_ON, 0x0000, sm.SWITCH_ON_DISABLED),
    (10, sm.SWITCHED_ON, 0x0002, sm.SWITCH_ON_DISABLED),
    (11, sm.OPERATION_ENABLED, 0x0002, sm.QUICK_STOP_ACTIVE),
    (11, sm.OPERATION_ENABLED, 0x000B, sm.QUICK_STOP_ACTIVE),
    (12, sm.QUICK_STOP_ACTIVE, 0x0000, sm.SWITCH_ON_DISABLED),
    (16, sm.QUICK_STOP_ACTIVE, 0x000F, sm.OPERATION_ENABLED),
    # no transition: the command does not apply in that state
    (None, sm.SWITCH_ON_DISABLED, 0x0007, sm.SWITCH_ON_DISABLED),
    (None, sm.SWITCH_ON_DISABLED, 0x000F, sm.SWITCH_ON_DISABLED),
    (None, sm.QUICK_STOP_ACTIVE, 0x0006, sm.QUICK_STOP_ACTIVE),  # shutdown is no way out of quick stop
    (None, sm.QUICK_STOP_ACTIVE, 0x0007, sm.QUICK_STOP_ACTIVE),
    (None, sm.OPERATION_ENABLED, 0x008F, sm.OPERATION_ENABLED),  # bit 7 outside fault: nothing
    (None, sm.FAULT, 0x000F, sm.FAULT),
]


@pytest.mark.parametrize(("transition", "before", "controlword", "after"), DEVICE_TRANSITIONS)
def test_device_transitions(transition: object, before: str, controlword: int, after: str) -> None:
    # quick stop option 6: the drive holds quick stop active, as the table's 12 and 16 need
    assert sm.step(before, controlword, 0x0000, quick_stop_option=6) == after


def test_device_automatic_transitions_and_fault_reset_on_the_edge_only() -> None:
    assert sm.step(sm.NOT_READY, 0x0000, 0x0000, 2) == sm.SWITCH_ON_DISABLED  # 1
    assert sm.step(sm.FAULT_REACTION_ACTIVE, 0x000F, 0x000F, 2) == sm.FAULT  # 14
    assert sm.step(sm.FAULT, 0x0080, 0x0000, 2) == sm.SWITCH_ON_DISABLED  # 15: rising edge of bit 7
    assert sm.step(sm.FAULT, 0x0080, 0x0080, 2) == sm.FAULT  # held high: no edge
    assert sm.step(sm.QUICK_STOP_ACTIVE, 0x0002, 0x0002, 2) == sm.SWITCH_ON_DISABLED  # 12 by itself (option 2)
    assert sm.step(sm.QUICK_STOP_ACTIVE, 0x000F, 0x0002, 2) == sm.SWITCH_ON_DISABLED  # no 16 with option 2


# (statusword the master sees, controlword it answers) while it enables the drive
MASTER_ENABLE = [(0x0000, 0x0000), (SOD, 0x0006), (RTSO, 0x0007), (SO, 0x000F), (OE, 0x000F),
                 (QSA, 0x0000), (FAULT, 0x0000), (0x021F, 0x0000)]


@pytest.mark.parametrize(("statusword", "controlword"), MASTER_ENABLE)
def test_master_enable_step(statusword: int, controlword: int) -> None:
    assert cia402.enable_step(statusword) == controlword


@pytest.mark.parametrize(("statusword", "controlword"), [
    (SOD, 0x0006), (RTSO, 0x0006), (SO, 0x0006), (OE, 0x0006), (QSA, 0x0002), (FAULT, 0x0000)])
def test_master_idle_step(statusword: int, controlword: int) -> None:
    assert cia402.idle_step(statusword) == controlword


@pytest.mark.parametrize("option", [2, 6])
def test_master_brings_a_drive_out_of_quick_stop(option: int) -> None:
    """Master and device each from its own table: out of quick stop active and back to
    operation enabled, whether the drive leaves quick stop by itself (2) or holds it (6)."""
    state, previous, words = sm.QUICK_STOP_ACTIVE, 0, []
    for _ in range(6):
        controlword = cia402.enable_step(sm.STATUSWORD[state] | sm.REMOTE)
        words.append(controlword)
        state, previous = sm.step(state, controlword, previous, option), controlword
    assert state == sm.OPERATION_ENABLED, words
    assert words[:4] == [0x0000, 0x0006, 0x0007, 0x000F]  # disable voltage (12), then 2, 3, 4


def test_error_codes_in_words() -> None:
    assert cia402.error_text(0x2310) == "0x2310 overcurrent"
    assert cia402.error_text(0x8250) == "0x8250 RPDO timeout"
    assert cia402.error_text(0x2399) == "0x2399 unlisted current error"
    assert cia402.describe(0x0218, 0x4210) == "fault, error 0x4210 excess temperature (device)"


def _axis_inputs(axis: DriveAxis, statusword: int, error: int = 0) -> None:
    axis.take_inputs(pack_tx(TxPdo(statusword, 0, 0, 0, error)))


def test_axis_writes_zero_torque_until_enabled_and_never_resets_itself() -> None:
    axis = DriveAxis("motor", Scaling(20000, 0.17, 1e-4))
    _axis_inputs(axis, 0x0250)
    assert unpack_rx(axis.outputs(0.1)).target_torque_permille == 0  # not enabled by the loop
    axis.enabled = True
    sent = []
    for statusword in (0x0250, 0x0231, 0x0233, 0x0237):
        _axis_inputs(axis, statusword)
        sent.append(unpack_rx(axis.outputs(0.1)))
    assert [p.controlword for p in sent] == [0x06, 0x07, 0x0F, 0x0F]
    assert [p.target_torque_permille for p in sent] == [0, 0, 0, 588]  # 0.1 / 0.17 N*m
    _axis_inputs(axis, 0x0218, 0x2310)
    assert axis.fault_code == 0x2310
    words = [unpack_rx(axis.outputs(0.1)).controlword for _ in range(5)]
    assert words == [0] * 5  # fault: disable voltage, no reset edge
    axis.request_fault_reset()
    words = [unpack_rx(axis.outputs(0.1)).controlword for _ in range(4)]
    assert words == [0x80, 0x80, 0x00, 0x00]  # one edge of bit 7


def test_axis_a_drive_leaving_operation_enabled_by_itself_is_not_enabled_again() -> None:
    axis = DriveAxis("motor", Scaling(20000, 0.17, 1e-4))
    axis.enabled = True
    _axis_inputs(axis, OE)
    words = []
    for statusword in (SOD, RTSO, RTSO):  # an internal stop (quick stop option 2 passes through at once)
        _axis_inputs(axis, statusword)
        words.append(unpack_rx(axis.outputs(0.1)).controlword)
    assert words == [0x06, 0x06, 0x06] and not axis.enabled  # shut down, not switched on again


def test_axis_a_drive_quick_stopping_by_itself_ends_the_enable() -> None:
    axis = DriveAxis("load", Scaling(20000, 0.17, 1e-4))
    axis.enabled = True
    _axis_inputs(axis, OE)
    assert unpack_rx(axis.outputs(0.1)).target_torque_permille == 588
    _axis_inputs(axis, QSA)  # its quick-stop input
    assert not axis.enabled
    assert unpack_rx(axis.outputs(0.1)).controlword == 0x0002  # held in quick stop: no way back by itself
    axis.enabled = True  # the operator's new enable: out by transition 12, then the sequence
    words = []
    for statusword in (QSA, SOD, RTSO, SO, OE):
        _axis_inputs(axis, statusword)
        words.append(unpack_rx(axis.outputs(0.1)).controlword)
    assert words == [0x00, 0x06, 0x07, 0x0F, 0x0F] and axis.enabled
