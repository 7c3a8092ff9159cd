"""What a loop analysis gives, for every controller kind, and the measures each kind takes
of its own loop: `LoopAnalysis`, the margins of a frequency response, the prefilter's
transfer function, and why a run's signals are not predicted.

Below the kinds' modules (runtime.design.analysis_*, twoinput, predicted) and
runtime.design.analysis, which dispatches to them: each kind builds its LoopAnalysis
from these without importing the dispatcher.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import control
import numpy as np

from runtime.config.load import Experiment
from runtime.design import loopmodel


@dataclass(frozen=True)
class LoopAnalysis:
    """What the model predicts for one loop. Frequencies in rad/s, margins in dB and
    degrees; None where a quantity does not exist (no crossover, no phase crossing)."""

    preset: str
    covered: bool
    note: str = ""
    stable: bool = False
    gain_margin_db: float | None = None
    phase_crossover_rad_s: float | None = None
    phase_margin_deg: float | None = None
    gain_crossover_rad_s: float | None = None
    sensitivity_peak: float | None = None
    sensitivity_peak_rad_s: float | None = None
    modes: tuple[tuple[float, float], ...] = ()  # (natural frequency, damping) of every pole pair
    flexible_mode: tuple[float, float] | None = None  # the least damped one in 40..1500 rad/s
    bandwidth_rad_s: float | None = None
    output: str = ""  # the controlled output the step responses show
    step_time_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    step: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per unit of reference
    torque_step: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per N*m added to the command
    omega_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    loop_gain: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))  # L(e^{jw dt})
    # numbers only some controller kinds have (key, words for a person, value, unit), e.g. the
    # DOB's load-step peak with and without it, the MIMO loop at the second motor's input
    kind_figures: tuple[tuple[str, str, float | None, str], ...] = ()
    learning: object | None = None  # RC, ILC: analysis_learning.Convergence, the learning's condition
    # the reference step (unit of `output`) whose torque command peaks at the torque limit:
    # a larger one clamps, and the linear step above is not what runs (None: not computed)
    largest_linear_step: float | None = None
    feedback_stable: bool | None = None  # RC, ILC: the feedback loop's own stability, apart from the learning

    def as_dict(self) -> dict:
        """The numbers (not the curves), for JSON and the console."""
        keys = ("preset", "covered", "note", "stable", "gain_margin_db", "phase_crossover_rad_s", "phase_margin_deg",
                "gain_crossover_rad_s", "sensitivity_peak", "sensitivity_peak_rad_s", "bandwidth_rad_s", "output")
        out = {k: getattr(self, k) for k in keys}
        out["flexible_mode"] = (None if self.flexible_mode is None else
                                {"frequency_rad_s": self.flexible_mode[0], "damping": self.flexible_mode[1]})
        out["modes"] = [{"frequency_rad_s": w, "damping": z} for w, z in self.modes]
        out.update({key: {"value": value, "unit": unit} for key, _words, value, unit in self.kind_figures})
        out["learning"] = None if self.learning is None else self.learning.as_dict()
        if self.largest_linear_step is not None:
            out["largest_linear_step"] = self.largest_linear_step
        return out


def not_covered_reason(experiment: Experiment) -> str | None:
    """Why the run's signals are not predicted (None: they are). An identification run's
    excitation is not a reference the loop model plays; its loop is analysed all the same."""
    preset = experiment.preset
    if preset.kind == "identify":
        return (f"{preset.name}: an identification run (a low-gain loop under excitation); its signals are not "
                "predicted (`motionbench analyze` gives the loop that holds the operating point)")
    return None


HOLDING_LOOP = ("the low-gain loop that holds the operating point; the excitation is added to its torque "
                "command")


def margins(loop: np.ndarray, omega_rad_s: np.ndarray, evaluate: Callable[[np.ndarray], np.ndarray] | None = None,
            ) -> tuple[float | None, float | None, float | None, float | None]:
    """(gain margin [dB], its phase crossover, phase margin [deg], its gain crossover) of the
    frequency response L on a grid: the smallest margins over every crossing (a flexible
    mode can cross 0 dB three times), as python-control's stability_margins reports them.
    With `evaluate` (omega -> L), each crossing is found again on a fine grid between its
    two grid points, so a sharp resonance costs no accuracy."""
    phase_margins, gain_margins = [], []
    for w_lo, w_hi in _crossing_intervals(loop, omega_rad_s, _magnitude_db):
        w, value = _crossing(w_lo, w_hi, loop, omega_rad_s, evaluate, _magnitude_db)
        margin = (180.0 + math.degrees(math.atan2(value.imag, value.real)) + 180.0) % 360.0 - 180.0
        phase_margins.append((abs(margin), margin, w))
    for w_lo, w_hi in _crossing_intervals(loop, omega_rad_s, _phase_turns):
        w, value = _crossing(w_lo, w_hi, loop, omega_rad_s, evaluate, _phase_turns)
        level = 20.0 * math.log10(abs(value))
        if level < 0.0:  # a gain increase by -level dB would put L through -1 here
            gain_margins.append((-level, w))
    pm = min(phase_margins) if phase_margins else (None, None, None)
    gm = min(gain_margins) if gain_margins else (None, None)
    return (_float(gm[0]), _float(gm[1]), _float(pm[1]), _float(pm[2]))


def _magnitude_db(loop: np.ndarray) -> np.ndarray:
    return 20.0 * np.log10(np.abs(loop))


def _phase_turns(loop: np.ndarray) -> np.ndarray:
    """Unwrapped phase in turns, shifted so that every -180 deg (mod 360) is an integer."""
    return (np.degrees(np.unwrap(np.angle(loop))) + 180.0) / 360.0


def _crossing_intervals(loop: np.ndarray, omega: np.ndarray, measure: Callable) -> list[tuple[float, float]]:
    """Grid intervals where `measure` crosses zero (dB) or an integer (turns)."""
    m = measure(loop)
    if measure is _magnitude_db:
        hits = np.nonzero(np.sign(m[:-1]) != np.sign(m[1:]))[0]
    else:
        hits = np.nonzero(np.floor(m[:-1]) != np.floor(m[1:]))[0]
    return [(float(omega[i]), float(omega[i + 1])) for i in hits]


def _crossing(w_lo: float, w_hi: float, loop: np.ndarray, omega: np.ndarray, evaluate: Callable | None,
              measure: Callable) -> tuple[float, complex]:
    """(frequency, L there) of the crossing in [w_lo, w_hi], interpolated linearly in log w."""
    if evaluate is not None:
        omega = np.geomspace(w_lo, w_hi, 65)
        loop = evaluate(omega)
    else:
        i = int(np.searchsorted(omega, w_lo))
        omega, loop = omega[i:i + 2], loop[i:i + 2]
    m = measure(loop)
    target = 0.0 if measure is _magnitude_db else None
    for i in range(len(m) - 1):
        edge = target if target is not None else math.floor(max(m[i], m[i + 1]))
        if (m[i] - edge) * (m[i + 1] - edge) <= 0.0 and m[i] != m[i + 1]:
            f = (edge - m[i]) / (m[i + 1] - m[i])
            return _log_interp(omega[i], omega[i + 1], f), loop[i] + f * (loop[i + 1] - loop[i])
    return float(omega[0]), complex(loop[0])


def _float(value: float | None) -> float | None:
    return None if value is None else float(value)


def _log_interp(a: float, b: float, f: float) -> float:
    return math.exp(math.log(a) + f * (math.log(b) - math.log(a)))


def prefilter_tf(experiment: Experiment, dt_s: float) -> control.TransferFunction:
    from runtime.design.preset_blocks import make_course_filter

    return loopmodel.filter_tf(make_course_filter(experiment.preset.prefilter, dt_s), dt_s)
