"""Plays a precomputed periodic excitation inside the cycle (loop process).

The whole period is built before the run (`design.build_schedule`); per cycle the
player only indexes a flat `array('d')` and adds the value to the torques, so the
cycle stays free of numpy and of allocations beyond CPython's number boxes.
"""

from __future__ import annotations

from array import array

from runtime import channels as ch
from runtime.config.schema import ExcitationSettings
from runtime.ident.design import build_schedule


class ExcitationPlayer:
    """Adds the excitation torque [N*m] to the motor and/or load torque, cycle by cycle."""

    def __init__(self, settings: ExcitationSettings, period_s: float) -> None:
        schedule = build_schedule(settings, period_s)
        excitation = schedule.excitation
        every = [excitation.realisation(m) for m in range(excitation.realisations)]
        self.samples_nm = array("d", [v for x in every for v in x.tolist()])  # realisation after realisation
        self.n = schedule.samples_per_period
        self.realisation_cycles = schedule.realisation_cycles
        self.start = schedule.start_cycle
        self.block_cycles = schedule.block_cycles
        self.end = schedule.end_cycle
        self.signs = tuple(schedule.signs)
        self.open_loop = settings.loop == "open"
        self.cycle = 0

    def reset(self) -> None:
        self.cycle = 0

    def apply(self, controller_nm: float, load_nm: float, row: array) -> tuple[float, float]:
        """(motor, load) torque of this cycle with the excitation added; records it."""
        k = self.cycle - self.start
        self.cycle += 1
        motor_nm = 0.0 if self.open_loop else controller_nm
        if k < 0 or self.cycle > self.end:
            row[ch.EXC_MOTOR] = 0.0
            row[ch.EXC_LOAD] = 0.0
            return motor_nm, load_nm
        value = self.samples_nm[(k % self.block_cycles) // self.realisation_cycles * self.n + k % self.n]
        motor_sign, load_sign = self.signs[k // self.block_cycles]
        row[ch.EXC_MOTOR] = motor_sign * value
        row[ch.EXC_LOAD] = load_sign * value
        return motor_nm + motor_sign * value, load_nm + load_sign * value
