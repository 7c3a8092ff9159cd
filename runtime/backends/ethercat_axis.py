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

from runtime.backends import cia402, pdo
from runtime.backends.cia402 import DriveState

GENERIC_FAULT = 0x1000  # reported when bit 3 is set but 0x603F holds 0


class DriveAxis:
    """The master's view of one drive.

    Per cycle only struct calls and arithmetic: the state, the controlword to send and the
    unit factors are derived once, when the statusword changes or at construction (the
    exchange budget, benchmarks/bench_ethercat.py).
    """

    def __init__(self, name: str, scaling: pdo.Scaling) -> None:
        self.name, self.scaling = name, scaling
        self.enabled = False  # the loop wants torque on this axis
        self.statusword = -1  # nothing received yet
        self.error_code = 0
        self.position_rad = self.velocity_rad_s = self.torque_nm = 0.0
        self._reset_cycles = 0  # cycles left of a fault-reset pulse (bit 7 high, then low)
        self.controlword = cia402.CW_SHUTDOWN
        self._rad_per_count = scaling.position_rad(1)
        self._rad_s_per_unit = scaling.velocity_rad_s(1)
        self._nm_per_permille = scaling.torque_nm(1)
        self._status_changed(0)

    def _status_changed(self, statusword: int) -> None:
        was_enabled = self.statusword >= 0 and self.state is DriveState.OPERATION_ENABLED
        self.statusword = statusword
        self.state = cia402.decode_state(statusword)
        self._enable_word, self._idle_word = cia402.enable_step(statusword), cia402.idle_step(statusword)
        if was_enabled and self.state is not DriveState.OPERATION_ENABLED:
            self.enabled = False  # the drive stopped by itself (quick stop, ...): no automatic re-enable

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
            self._reset_cycles -= 1
            self.controlword = cia402.CW_FAULT_RESET if self._reset_cycles >= 2 else cia402.CW_DISABLE_VOLTAGE
        elif not self.enabled:
            self.controlword = self._idle_word
        else:
            self.controlword = self._enable_word
        on = self.enabled and self.state is DriveState.OPERATION_ENABLED
        permille = self.scaling.torque_permille(torque_nm) if on else 0
        return pdo.pack_rx_fields(self.controlword, permille, 0, pdo.MODE_CST)

    def take_inputs(self, data: bytes) -> None:
        """Decode the TxPDO received this cycle."""
        statusword, counts, velocity, torque, self.error_code = pdo.unpack_tx_fields(data)
        if statusword != self.statusword:
            self._status_changed(statusword)
        if statusword & cia402.SW_FAULT:
            self.enabled = False  # a fault ends this enable: only a new enable() after a reset
        self.position_rad = counts * self._rad_per_count
        self.velocity_rad_s = velocity * self._rad_s_per_unit
        self.torque_nm = torque * self._nm_per_permille

    def describe(self) -> str:
        return f"{self.name}: {cia402.describe(self.statusword, self.fault_code)}"
