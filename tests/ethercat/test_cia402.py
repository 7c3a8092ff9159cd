"""The CiA 402 state machine: decoding, the enable sequence, fault reset on an edge only."""

from __future__ import annotations

import pytest

from runtime.backends import cia402
from runtime.backends.cia402 import DriveState as S
from runtime.backends.ethercat_axis import DriveAxis
from runtime.backends.pdo import Scaling, unpack_rx, pack_tx, TxPdo


@pytest.mark.parametrize(("statusword", "state"), [
    (0x0000, S.NOT_READY_TO_SWITCH_ON), (0x0250, S.SWITCH_ON_DISABLED), (0x0231, S.READY_TO_SWITCH_ON),
    (0x0233, S.SWITCHED_ON), (0x0237, S.OPERATION_ENABLED), (0x0217, S.QUICK_STOP_ACTIVE),
    (0x021F, S.FAULT_REACTION_ACTIVE), (0x0218, S.FAULT), (0x0208, S.FAULT)])
def test_decode(statusword: int, state: S) -> None:
    assert cia402.decode_state(statusword) is state
    assert cia402.decode_state(cia402.STATUSWORD_OF[state]) is state


def test_enable_sequence_device_and_master_agree() -> None:
    state, previous, words = S.SWITCH_ON_DISABLED, 0, []
    for _ in range(5):
        controlword = cia402.enable_step(cia402.STATUSWORD_OF[state])
        words.append(controlword)
        state, previous = cia402.next_state(state, controlword, previous), controlword
    assert words[:3] == [cia402.CW_SHUTDOWN, cia402.CW_SWITCH_ON, cia402.CW_ENABLE_OPERATION]
    assert state is S.OPERATION_ENABLED


def test_fault_leaves_only_on_a_rising_edge_of_bit_7() -> None:
    assert cia402.next_state(S.FAULT, cia402.CW_ENABLE_OPERATION, 0) is S.FAULT
    assert cia402.next_state(S.FAULT, 0x80, 0x80) is S.FAULT  # held high: no edge
    assert cia402.next_state(S.FAULT, 0x80, 0x00) is S.SWITCH_ON_DISABLED
    assert cia402.enable_step(0x0218) == cia402.CW_DISABLE_VOLTAGE  # the master never resets by itself


def test_quick_stop_and_disable() -> None:
    assert cia402.next_state(S.OPERATION_ENABLED, cia402.CW_QUICK_STOP, 0x0F) is S.QUICK_STOP_ACTIVE
    assert cia402.next_state(S.OPERATION_ENABLED, cia402.CW_DISABLE_VOLTAGE, 0x0F) is S.SWITCH_ON_DISABLED
    assert cia402.next_state(S.OPERATION_ENABLED, cia402.CW_SWITCH_ON, 0x0F) is S.SWITCHED_ON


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
