"""From a preset's `excitation` section to the signal and its schedule in loop cycles.

Both the loop process (which plays the signal) and the server (which estimates from
the recording) build the same `Schedule` from the same settings, so that each knows
exactly which cycles hold which period of which block.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from runtime.config.schema import ExcitationSettings, Preset, Rig
from runtime.errors import ConfigError
from runtime.ident.excitation import Excitation, chirp, multisine, multisine_bins, prbs

# excitation sign of (motor, load) in each block; with both motors the two blocks
# form an invertible 2x2 design [[1, 1], [1, -1]] (orthogonal, equal power)
_BLOCK_SIGNS = {"motor": ((1.0, 0.0),), "load": ((0.0, 1.0),), "both": ((1.0, 1.0), (1.0, -1.0))}


@dataclass(frozen=True)
class Schedule:
    """Where the excitation sits in a run, in loop cycles counted from the run's start."""

    excitation: Excitation
    start_cycle: int
    transient_periods: int
    periods: int
    signs: tuple[tuple[float, float], ...]  # (motor, load) sign per block

    @property
    def samples_per_period(self) -> int:
        return self.excitation.samples_per_period

    @property
    def realisations(self) -> int:
        """Random-phase realisations per block, one after the other (1: one signal)."""
        return self.excitation.realisations

    @property
    def realisation_cycles(self) -> int:
        return (self.transient_periods + self.periods) * self.samples_per_period

    @property
    def block_cycles(self) -> int:
        return self.realisations * self.realisation_cycles

    @property
    def end_cycle(self) -> int:
        return self.start_cycle + len(self.signs) * self.block_cycles

    def period_start(self, block: int, period: int, realisation: int = 0) -> int:
        """First cycle of averaged period `period` (0-based, transients excluded) of
        `realisation` in `block`."""
        return (self.start_cycle + block * self.block_cycles + realisation * self.realisation_cycles
                + (self.transient_periods + period) * self.samples_per_period)


def samples_per_period(settings: ExcitationSettings, period_s: float) -> int:
    """N of the signal at the loop period T; raises ConfigError if not a whole number."""
    if settings.signal == "prbs":
        return settings.prbs_divider * ((1 << settings.prbs_order) - 1)
    n = settings.period_s / period_s
    if abs(n - round(n)) > 1e-6 * n or round(n) < 8:
        raise ConfigError([f"excitation.period_s: {settings.period_s} s must be a whole number (>= 8) "
                           f"of loop periods ({period_s} s)"])
    return round(n)


def build_excitation(settings: ExcitationSettings, period_s: float) -> Excitation:
    """The excitation signal of `settings` at the loop period `period_s` [s]."""
    n = samples_per_period(settings, period_s)
    if settings.signal == "prbs":
        return prbs(settings.prbs_order, settings.prbs_divider, settings.amplitude_nm, period_s)
    if settings.signal == "chirp":
        return chirp(settings.f_min_hz, settings.f_max_hz, n, settings.amplitude_nm, period_s)
    bins = multisine_bins(settings.f_min_hz, settings.f_max_hz, n, period_s, settings.lines,
                          settings.lines_per_decade)
    return multisine(bins, n, settings.amplitude_nm, period_s, settings.phases == "low_crest", settings.realisations)


def build_schedule(settings: ExcitationSettings, period_s: float) -> Schedule:
    excitation = build_excitation(settings, period_s)
    return Schedule(excitation, round(settings.start_s / period_s), settings.transient_periods,
                    settings.periods, _BLOCK_SIGNS[settings.input])


def analysis_bins(schedule: Schedule, settings: ExcitationSettings) -> np.ndarray:
    """The excited bins inside the preset's band [f_min_hz, f_max_hz]."""
    f = schedule.excitation.frequencies_hz
    keep = (f >= settings.f_min_hz * (1 - 1e-9)) & (f <= settings.f_max_hz * (1 + 1e-9))
    return schedule.excitation.bins[keep]


def excitation_problems(preset: Preset, rig: Rig, source: str) -> list[str]:
    """Problems of an identification preset that only show against its rig."""
    settings = preset.excitation
    if settings is None:
        return []
    try:
        schedule = build_schedule(settings, rig.period_s)
    except ConfigError as exc:
        return [f"{source}: {line}" for line in exc.problems]
    problems = []
    nyquist_hz = 0.5 / rig.period_s
    if settings.f_max_hz >= nyquist_hz:
        problems.append(f"{source}: excitation.f_max_hz: {settings.f_max_hz} must be below Nyquist, {nyquist_hz:g} Hz")
    if len(analysis_bins(schedule, settings)) == 0:
        problems.append(f"{source}: excitation: no excited frequency lies in f_min_hz..f_max_hz")
    needed_s = schedule.end_cycle * rig.period_s
    if preset.duration_s + 1e-9 < needed_s:
        problems.append(f"{source}: duration_s: {preset.duration_s} s is shorter than the excitation, which "
                        f"needs {math.ceil(needed_s * 1000) / 1000} s (start_s + blocks x realisations x (transient_periods "
                        f"+ periods) x period)")
    limit = min(rig.limits.torque_limit_nm, preset.safety.torque_limit_nm or rig.limits.torque_limit_nm)
    if settings.amplitude_nm >= limit:
        problems.append(f"{source}: excitation.amplitude_nm: {settings.amplitude_nm} must stay below the torque "
                        f"limit {limit} N*m")
    return problems
