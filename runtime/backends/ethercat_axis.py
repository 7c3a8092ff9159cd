"""One drive's cyclic logic, without the bus: what to send, how to read what came back.

Kept apart from `ethercat.py` (the only module that imports pysoem) so that it is
tested without a bus. Per cycle, `outputs` turns a torque [N*m] into the RxPDO bytes
and `take_inputs` turns the TxPDO bytes into SI values. The CiA 402 rules of DESIGN 8:
zero torque until the drive shows operation enabled; enable with 0x06 -> 0x07 -> 0x0F
(from quick stop active 0x00 first); a drive that leaves operation enabled by itself
(its quick-stop input, an internal stop) ends the enable, as a fault does; a fault
stays until `request_fault_reset` sends one rising edge of bit 7; never an automatic
reset or re-enable.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from runtime.backends import cia402, pdo
from runtime.backends.cia402 import DriveState
from runtime.backends.pdo import INT16_MAX, INT16_MIN
from runtime.errors import BackendError

GENERIC_FAULT = 0x1000  # reported when bit 3 is set but 0x603F holds 0
# the cycle's struct calls as module globals: one lookup each per cycle, not two
_pack_rx, _unpack_tx, _MODE_CST = pdo.pack_rx_fields, pdo.unpack_tx_fields, pdo.MODE_CST


class DriveAxis:
    """The master's view of one drive.

    Per cycle only one struct call and a few float operations each way: the state, the
    controlword, the whole RxPDO while no torque is wanted and the unit factors are derived
    once, when the statusword or `enabled` changes (the exchange budget: on a shared machine
    every attribute and call of the cycle runs with cold caches after the loop's sleep,
    benchmarks/bench_ethercat.py).
    """

    __slots__ = ("name", "scaling", "statusword", "state", "error_code", "position_rad", "velocity_rad_s",
                 "torque_nm", "_word", "_enabled", "_on", "_still", "_enable_word", "_idle_word",
                 "_reset_cycles", "_rad_per_count", "_rad_s_per_unit", "_nm_per_permille", "_signed_1000",
                 "_rated_nm")

    def __init__(self, name: str, scaling: pdo.Scaling) -> None:
        self.name, self.scaling = name, scaling
        self._enabled = False  # the loop wants torque on this axis
        self.statusword = -1  # nothing received yet
        self.error_code = 0
        self.position_rad = self.velocity_rad_s = self.torque_nm = 0.0
        self._reset_cycles = 0  # cycles left of a fault-reset pulse (bit 7 high, then low)
        self._rad_per_count = scaling.position_rad(1)
        self._rad_s_per_unit = scaling.velocity_rad_s(1)
        self._nm_per_permille = scaling.torque_nm(1)
        # Scaling.torque_permille's arithmetic, inline: direction * nm * 1000 / rated
        self._signed_1000, self._rated_nm = scaling.direction * 1000.0, scaling.rated_torque_nm
        self._status_changed(0)

    @property
    def enabled(self) -> bool:
        """The loop wants torque on this axis; a drive in fault is not enabled (only a new
        enable after the operator's reset)."""
        return self._enabled

    @enabled.setter
    def enabled(self, on: bool) -> None:
        self._enabled = on and not self.statusword & cia402.SW_FAULT
        self._refresh()

    def _status_changed(self, statusword: int) -> None:
        was_enabled = self.statusword >= 0 and self.state is DriveState.OPERATION_ENABLED
        self.statusword = statusword
        self.state = cia402.decode_state(statusword)
        self._enable_word, self._idle_word = cia402.enable_step(statusword), cia402.idle_step(statusword)
        if was_enabled and self.state is not DriveState.OPERATION_ENABLED:
            self._enabled = False  # the drive stopped by itself (quick stop, ...): no automatic re-enable
        if statusword & cia402.SW_FAULT:
            self._enabled = False  # a fault ends this enable: only a new enable() after a reset
        self._refresh()

    def _refresh(self) -> None:
        """What `outputs` sends, derived again after a change of statusword or `enabled`."""
        self._word = self._enable_word if self._enabled else self._idle_word  # the controlword, outside a reset
        self._on = self._enabled and self.state is DriveState.OPERATION_ENABLED
        self._still = pdo.pack_rx_fields(self._word, 0, 0, pdo.MODE_CST)  # the RxPDO at zero torque

    @property
    def fault_code(self) -> int:
        """0x603F while the drive shows a fault (bit 3), else 0."""
        if not cia402.is_fault(self.statusword):
            return 0
        return self.error_code or GENERIC_FAULT

    def request_fault_reset(self) -> None:
        """Send one rising edge of controlword bit 7 (the operator's reset)."""
        self._reset_cycles = 4  # two cycles high, two low: an edge the drive cannot miss

    def outputs(self, torque_nm: float) -> bytes:
        """The RxPDO for this cycle; torque only while operation is enabled."""
        if self._reset_cycles:
            return self._reset_step()
        if not self._on:
            return self._still
        permille = round(torque_nm * self._signed_1000 / self._rated_nm)
        if permille > INT16_MAX:
            permille = INT16_MAX
        elif permille < INT16_MIN:
            permille = INT16_MIN
        return pdo.pack_rx_fields(self._word, permille, 0, pdo.MODE_CST)

    def _reset_step(self) -> bytes:
        """One cycle of the reset pulse, at zero torque: the drive is in fault."""
        self._reset_cycles -= 1
        word = cia402.CW_FAULT_RESET if self._reset_cycles >= 2 else cia402.CW_DISABLE_VOLTAGE
        return pdo.pack_rx_fields(word, 0, 0, pdo.MODE_CST)

    def take_inputs(self, data: bytes) -> None:
        """Decode the TxPDO received this cycle."""
        statusword, counts, velocity, torque, self.error_code = pdo.unpack_tx_fields(data)
        if statusword != self.statusword:
            self._status_changed(statusword)  # a fault bit comes with a change of statusword
        self.position_rad = counts * self._rad_per_count
        self.velocity_rad_s = velocity * self._rad_s_per_unit
        self.torque_nm = torque * self._nm_per_permille

    def describe(self) -> str:
        return f"{self.name}: {cia402.describe(self.statusword, self.fault_code)}"


def build_exchange(io: tuple, motor: DriveAxis, load: DriveAxis, expected_wkc: int) -> Callable[[float, float], int]:
    """`exchange(motor_torque_nm, load_torque_nm)`: one process-data exchange of both drives,
    returning the working counter received, built for these axes and calls.

    `io` is the backend's bound calls and the receive timeout, `ethercat.cyclic_calls`: the
    motor's and the load's output setters, send, receive, the motor's and the load's input
    getters. It is `outputs` and `take_inputs` of both axes in one function: on a shared
    machine the cycle runs with cold caches after the loop's sleep, where every attribute
    and call costs (benchmarks/bench_ethercat.py), so the axes' fixed unit factors, the
    timeout, the expected working counter and the calls are the closure's own variables,
    read without an attribute look-up. The rare paths (a reset pulse, a changed statusword)
    stay the axes' methods. The inputs are taken only when `expected_wkc` came back.
    """
    set_motor, set_load, send, receive, get_motor, get_load, timeout_us = io
    m_signed, m_rated, m_rad, m_rad_s, m_nm = _factors(motor)
    l_signed, l_rated, l_rad, l_rad_s, l_nm = _factors(load)
    timeout_us, expected_wkc = int(timeout_us), int(expected_wkc)
    low, high, mode = INT16_MIN, INT16_MAX, _MODE_CST
    pack_rx, unpack_tx = _pack_rx, _unpack_tx

    def exchange(motor_torque_nm: float, load_torque_nm: float) -> int:
        if motor._reset_cycles or load._reset_cycles:
            set_motor(motor.outputs(motor_torque_nm))
            set_load(load.outputs(load_torque_nm))
        else:  # zero torque and the idle controlword while an axis is not `_on` (Scaling.torque_permille)
            motor_permille = round(motor_torque_nm * m_signed / m_rated) if motor._on else 0
            motor_permille = high if motor_permille > high else low if motor_permille < low else motor_permille
            load_permille = round(load_torque_nm * l_signed / l_rated) if load._on else 0
            load_permille = high if load_permille > high else low if load_permille < low else load_permille
            set_motor(pack_rx(motor._word, motor_permille, 0, mode))
            set_load(pack_rx(load._word, load_permille, 0, mode))
        send()
        wkc = receive(timeout_us)
        if wkc != expected_wkc:
            return wkc
        statusword, counts, velocity, torque, motor.error_code = unpack_tx(get_motor())
        if statusword != motor.statusword:
            motor._status_changed(statusword)
        motor.position_rad, motor.velocity_rad_s, motor.torque_nm = counts * m_rad, velocity * m_rad_s, torque * m_nm
        statusword, counts, velocity, torque, load.error_code = unpack_tx(get_load())
        if statusword != load.statusword:
            load._status_changed(statusword)
        load.position_rad, load.velocity_rad_s, load.torque_nm = counts * l_rad, velocity * l_rad_s, torque * l_nm
        return wkc

    return exchange


def _factors(axis: DriveAxis) -> tuple[float, float, float, float, float]:
    """An axis' fixed unit factors (torque scale, rated torque, rad per count, rad/s per
    velocity unit, N*m per permille), each checked finite."""
    values = {"signed_1000": axis._signed_1000, "rated_nm": axis._rated_nm, "rad_per_count": axis._rad_per_count,
              "rad_s_per_unit": axis._rad_s_per_unit, "nm_per_permille": axis._nm_per_permille}
    for name, value in values.items():
        if not math.isfinite(value):
            raise BackendError(f"{axis.name} drive: its unit factor {name} is {value!r}; the rig's ethercat "
                               f"{axis.name} drive needs a finite, non-zero rated_torque_nm, encoder_counts_per_rev "
                               "and velocity_rad_s_per_unit")
    return tuple(values.values())
