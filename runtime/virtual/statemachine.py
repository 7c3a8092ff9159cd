"""The device side of the CiA 402 power drive state machine (IEC 61800-7-201, CiA 402-2).

Written from the standard's tables on its own, not from the master's `cia402` module,
so that an end-to-end test catches a misreading on either side. The controlword
commands (bits 7, 3, 2, 1, 0; x = any):

    shutdown                   0 x 1 1 0    transitions 2, 6, 8
    switch on                  0 0 1 1 1    3
    switch on + enable op.     0 1 1 1 1    3 + 4
    disable voltage            0 x x 0 x    7, 9, 10, 12
    quick stop                 0 x 0 1 x    7, 10, 11
    disable operation          0 0 1 1 1    5
    enable operation           0 1 1 1 1    4, 16
    fault reset                rising edge of bit 7    15

Quick stop option code 0x605A: 0..4 leave quick stop active for switch on disabled by
themselves once stopped (transition 12, here on the next cycle: the virtual drive
removes torque at once); 5..8 hold quick stop active until disable voltage (12) or
enable operation (16).
"""

from __future__ import annotations

NOT_READY, SWITCH_ON_DISABLED, READY, SWITCHED_ON = "not ready to switch on", "switch on disabled", \
    "ready to switch on", "switched on"
OPERATION_ENABLED, QUICK_STOP_ACTIVE = "operation enabled", "quick stop active"
FAULT_REACTION_ACTIVE, FAULT = "fault reaction active", "fault"

# statusword 0x6041 of each state (table "state coding"): bits 6 switch on disabled, 5 quick
# stop (1 = not active), 3 fault, 2 operation enabled, 1 switched on, 0 ready to switch on;
# bit 4 voltage enabled while the power stage may carry current; bit 9 remote is added
STATUSWORD = {
    NOT_READY: 0x0000,
    SWITCH_ON_DISABLED: 0x0040,
    READY: 0x0021,
    SWITCHED_ON: 0x0033,
    OPERATION_ENABLED: 0x0037,
    QUICK_STOP_ACTIVE: 0x0017,
    FAULT_REACTION_ACTIVE: 0x000F,
    FAULT: 0x0008,
}
REMOTE = 0x0200
QUICK_STOP_BIT = 0x0004  # controlword bit 2: 0 = quick stop
QUICK_STOP_HOLDS = range(5, 9)  # 0x605A values that stay in quick stop active


def command(controlword: int) -> str:
    """The command a controlword carries (bit 7 set: none, the edge is looked at apart)."""
    if controlword & 0x80:
        return "fault reset"
    if controlword & 0x02 == 0:
        return "disable voltage"
    if controlword & 0x06 == 0x02:
        return "quick stop"
    if controlword & 0x07 == 0x06:
        return "shutdown"
    if controlword & 0x0F == 0x07:
        return "switch on"  # also "disable operation" (transition 5)
    return "enable operation"  # 0x0F: also "switch on + enable operation" (3 + 4)


_NEXT = {  # (state, command) -> state; a pair not listed is no transition
    (SWITCH_ON_DISABLED, "shutdown"): READY,  # 2
    (READY, "switch on"): SWITCHED_ON,  # 3
    (READY, "enable operation"): OPERATION_ENABLED,  # 3 + 4
    (READY, "disable voltage"): SWITCH_ON_DISABLED,  # 7
    (READY, "quick stop"): SWITCH_ON_DISABLED,  # 7
    (SWITCHED_ON, "enable operation"): OPERATION_ENABLED,  # 4
    (SWITCHED_ON, "shutdown"): READY,  # 6
    (SWITCHED_ON, "disable voltage"): SWITCH_ON_DISABLED,  # 10
    (SWITCHED_ON, "quick stop"): SWITCH_ON_DISABLED,  # 10
    (OPERATION_ENABLED, "switch on"): SWITCHED_ON,  # 5
    (OPERATION_ENABLED, "shutdown"): READY,  # 8
    (OPERATION_ENABLED, "disable voltage"): SWITCH_ON_DISABLED,  # 9
    (OPERATION_ENABLED, "quick stop"): QUICK_STOP_ACTIVE,  # 11
    (QUICK_STOP_ACTIVE, "disable voltage"): SWITCH_ON_DISABLED,  # 12
}


def step(state: str, controlword: int, previous_controlword: int, quick_stop_option: int) -> str:
    """The state after the drive reads `controlword` in `state` (one firmware cycle)."""
    if state == NOT_READY:
        return SWITCH_ON_DISABLED  # 1: self-test done
    if state == FAULT_REACTION_ACTIVE:
        return FAULT  # 14: the reaction (torque off) is done within the cycle
    if state == FAULT:
        rising = controlword & 0x80 and not previous_controlword & 0x80
        return SWITCH_ON_DISABLED if rising else FAULT  # 15
    what = command(controlword)
    if state == QUICK_STOP_ACTIVE:
        if quick_stop_option not in QUICK_STOP_HOLDS:
            return SWITCH_ON_DISABLED  # 12 by itself: stopped
        if what == "enable operation":
            return OPERATION_ENABLED  # 16
    return _NEXT.get((state, what), state)
