"""The CiA 402 drive state machine (IEC 61800-7-201), decoded and commanded in words.

Pure functions of the statusword 0x6041 and the controlword 0x6040, the master's side
only: the virtual drives implement the device side from the standard on their own
(`runtime/virtual/statemachine.py`), so a misreading here shows up end to end.

Master-side rules kept here (DESIGN 8): zero torque is written before enabling; the
enable sequence is shutdown 0x06 -> switch on 0x07 -> enable operation 0x0F; out of
quick stop active the way is disable voltage 0x00 (transition 12) and the same
sequence again, never enable operation (transition 16, which only drives with a quick
stop option code 5..8 offer); a fault is reset only by a rising edge of controlword
bit 7, sent on the operator's reset, never automatically.
"""

from __future__ import annotations

from enum import Enum

# controlword 0x6040 commands (bits 0..3, 7)
CW_DISABLE_VOLTAGE = 0x0000
CW_SHUTDOWN = 0x0006
CW_SWITCH_ON = 0x0007
CW_ENABLE_OPERATION = 0x000F
CW_QUICK_STOP = 0x0002
CW_FAULT_RESET = 0x0080  # acts on the rising edge of bit 7

# statusword 0x6041 bits
SW_READY_TO_SWITCH_ON = 0x0001
SW_SWITCHED_ON = 0x0002
SW_OPERATION_ENABLED = 0x0004
SW_FAULT = 0x0008
SW_VOLTAGE_ENABLED = 0x0010
SW_QUICK_STOP = 0x0020  # 1 = quick stop NOT active
SW_SWITCH_ON_DISABLED = 0x0040
SW_WARNING = 0x0080
SW_REMOTE = 0x0200
SW_TARGET_REACHED = 0x0400


class DriveState(Enum):
    """The eight states of the CiA 402 power drive state machine."""

    NOT_READY_TO_SWITCH_ON = "not ready to switch on"
    SWITCH_ON_DISABLED = "switch on disabled"
    READY_TO_SWITCH_ON = "ready to switch on"
    SWITCHED_ON = "switched on"
    OPERATION_ENABLED = "operation enabled"
    QUICK_STOP_ACTIVE = "quick stop active"
    FAULT_REACTION_ACTIVE = "fault reaction active"
    FAULT = "fault"


# (mask, value, state), CiA 402 table 30; the first match wins
_DECODE = (
    (0x4F, 0x00, DriveState.NOT_READY_TO_SWITCH_ON),
    (0x4F, 0x40, DriveState.SWITCH_ON_DISABLED),
    (0x6F, 0x21, DriveState.READY_TO_SWITCH_ON),
    (0x6F, 0x23, DriveState.SWITCHED_ON),
    (0x6F, 0x27, DriveState.OPERATION_ENABLED),
    (0x6F, 0x07, DriveState.QUICK_STOP_ACTIVE),
    (0x4F, 0x0F, DriveState.FAULT_REACTION_ACTIVE),
    (0x4F, 0x08, DriveState.FAULT),
)

def decode_state(statusword: int) -> DriveState:
    """The drive state a statusword shows."""
    for mask, value, state in _DECODE:
        if statusword & mask == value:
            return state
    raise ValueError(f"statusword 0x{statusword:04X} shows no CiA 402 state")  # unreachable: 0x4F covers all


def is_fault(statusword: int) -> bool:
    """Bit 3 of 0x6041: the drive reports a fault."""
    return bool(statusword & SW_FAULT)


def enable_step(statusword: int) -> int:
    """The controlword that takes a drive one step towards operation enabled.

    CiA 402 transitions 2 (0x06), 3 (0x07), 4 (0x0F); from quick stop active 12 (0x00)
    first, since shutdown is no transition there. Never resets a fault: a drive in fault
    gets "disable voltage" and stays there until the operator asks for `CW_FAULT_RESET`
    (see `EtherCatBackend.reset_faults`).
    """
    state = decode_state(statusword)
    if state in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE, DriveState.NOT_READY_TO_SWITCH_ON,
                 DriveState.QUICK_STOP_ACTIVE):
        return CW_DISABLE_VOLTAGE
    if state is DriveState.SWITCH_ON_DISABLED:
        return CW_SHUTDOWN
    if state is DriveState.READY_TO_SWITCH_ON:
        return CW_SWITCH_ON
    return CW_ENABLE_OPERATION  # switched on or already enabled


def idle_step(statusword: int) -> int:
    """The controlword while no torque is wanted: shutdown (0x06, transitions 2, 6, 8);
    disable voltage in fault; in quick stop active the quick stop command itself (0x02,
    no transition), so that the drive's own stop is not cut short: the way out (0x00,
    transition 12) is the operator's next enable."""
    state = decode_state(statusword)
    if state in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
        return CW_DISABLE_VOLTAGE
    if state is DriveState.QUICK_STOP_ACTIVE:
        return CW_QUICK_STOP
    return CW_SHUTDOWN


# generic CiA 301 / CiA 402 error codes (0x603F); vendor codes fall back to their group
ERROR_TEXT = {
    0x0000: "no error",
    0x1000: "generic error",
    0x2310: "overcurrent",
    0x2320: "short circuit / earth leakage",
    0x3210: "DC link overvoltage",
    0x3220: "DC link undervoltage",
    0x4210: "excess temperature (device)",
    0x4310: "excess temperature (drive)",
    0x5113: "supply voltage of the electronics too low",
    0x6320: "parameter error",
    0x7121: "motor blocked",
    0x7305: "incremental sensor 1 fault",
    0x7320: "position sensor error",
    0x8130: "heartbeat / life guard error",
    0x8250: "RPDO timeout",
    0x8611: "following error",
    0xFF01: "virtual drive: injected fault",
}


def error_text(code: int) -> str:
    """An 0x603F error code in words, e.g. "0x2310 overcurrent"."""
    words = ERROR_TEXT.get(code)
    if words is None:
        group = {0x2: "current", 0x3: "voltage", 0x4: "temperature", 0x5: "device hardware",
                 0x6: "device software", 0x7: "additional modules", 0x8: "monitoring / communication",
                 0xF: "additional functions"}.get(code >> 12, "manufacturer specific")
        words = f"unlisted {group} error"
    return f"0x{code:04X} {words}"


def describe(statusword: int, error_code: int = 0) -> str:
    """One line for the operator: state, warning and error in words."""
    text = decode_state(statusword).value
    if statusword & SW_WARNING:
        text += ", warning"
    if error_code:
        text += f", error {error_text(error_code)}"
    return text
