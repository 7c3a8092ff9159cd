"""Iterative learning control (paper, section 4.4): a correction table learnt trial after
trial from the previous trial's tracking error. The chain adds it to the position
reference of the existing cascade (serial architecture): the loop the learning sees is
then the reference response T, which is near 1 at low frequency, with a phase lag that a
lead of a few tens of milliseconds makes up.

    u_{j+1} = Q( u_j + L e_j )       computed between trials, never inside a cycle

PD-type:       L e = kp e[k + lead] + kd (e[k + lead] - e[k + lead - 1]) / dt
               (lead samples make up for the delay, the lag and the plant's phase)
model-based:   L e = alpha * IFFT( FFT(e) / T(e^{jw dt}) ), T the reference response
               of the loop model (frequency-domain inversion, regularised where T is tiny;
               the FFT zero-padded to twice the trial so that nothing wraps around)
Q:             zero-phase Butterworth low-pass (forward and backward) at q_cutoff_hz: the
               robustness filter that stops learning where the model is not trusted.

Per cycle: `torque_at(k)` reads the table and `record(k, e)` writes the error, both list
indexing on preallocated lists; `learn()` runs once at the end of a trial.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import butter, sosfiltfilt

from runtime.blocks.filters import check_period


class TrialLearning:
    """What every ILC law shares: the correction table of one trial of `samples` cycles,
    the error recorded in it, the RMS error of each finished trial (`trial_rms`, error
    units) and the robustness filter Q; a law supplies `_step(e)`, its L e."""

    __slots__ = ("dt_s", "samples", "kind", "table", "errors", "trial_rms", "_sos")

    def __init__(self, kind: str, samples: int, dt_s: float, q_cutoff_hz: float | None) -> None:
        check_period(dt_s)
        if samples < 8:
            raise ValueError(f"an ILC trial needs at least 8 samples, got {samples}")
        self.dt_s, self.samples, self.kind = dt_s, samples, kind
        self.table = [0.0] * samples
        self.errors = [0.0] * samples
        self.trial_rms: list[float] = []
        self._sos = None
        if q_cutoff_hz is not None:
            if not 0.0 < q_cutoff_hz < 0.5 / dt_s:
                raise ValueError(f"q_cutoff_hz must lie in (0, {0.5 / dt_s:g}) Hz, got {q_cutoff_hz!r}")
            self._sos = butter(4, q_cutoff_hz, btype="lowpass", fs=1.0 / dt_s, output="sos")

    def torque_at(self, k: int) -> float:
        """The learnt correction for sample k of the trial (0 outside it)."""
        return self.table[k] if 0 <= k < self.samples else 0.0

    def record(self, k: int, error: float) -> None:
        if 0 <= k < self.samples:
            self.errors[k] = error

    def learn(self) -> None:
        """End of a trial: note its RMS error, update the table for the next trial."""
        e = np.asarray(self.errors)
        self.trial_rms.append(float(np.sqrt(np.mean(e * e))))
        u = np.asarray(self.table) + self._step(e)
        if self._sos is not None:
            u = sosfiltfilt(self._sos, u)
        self.table[:] = [float(v) for v in u]  # in place: the cycle holds the list

    def _step(self, e: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def step_matrix(self) -> np.ndarray:
        """L (samples, samples): the law's map from a trial's error to its change of the
        table, column by column from `_step` itself (every law is linear), for the lifted
        convergence analysis (runtime.design.analysis_learning)."""
        return np.column_stack([self._step(column) for column in np.eye(self.samples)])

    def filter_matrix(self) -> np.ndarray:
        """Q (samples, samples): the robustness filter as `learn()` applies it (the forward
        and backward pass with its edge padding is linear too); the identity without one."""
        identity = np.eye(self.samples)
        return identity if self._sos is None else sosfiltfilt(self._sos, identity, axis=0)


class IterativeLearning(TrialLearning):
    """PD-type or frequency-domain model-based learning (the module's docstring)."""

    __slots__ = ("kp", "kd", "lead", "alpha", "_inverse")

    def __init__(self, kind: str, samples: int, dt_s: float, *, kp: float = 0.0, kd: float = 0.0, lead: int = 0,
                 alpha: float = 1.0, q_cutoff_hz: float | None = None, sensitivity: np.ndarray | None = None) -> None:
        if kind not in ("pd", "model"):
            raise ValueError(f"unknown ILC kind {kind!r}; expected pd or model")
        super().__init__(kind, samples, dt_s, q_cutoff_hz)
        self.kp, self.kd, self.lead, self.alpha = kp, kd, lead, alpha
        self._inverse = None
        if kind == "model":
            if sensitivity is None or len(sensitivity) != samples + 1:
                raise ValueError("model-based ILC needs the loop's response at the rfft frequencies of two trials' length")
            self._inverse = 1.0 / np.asarray(sensitivity)

    def _step(self, e: np.ndarray) -> np.ndarray:
        if self.kind == "pd":
            shifted = np.concatenate([e[self.lead:], np.zeros(self.lead)])
            return self.kp * shifted + self.kd * np.diff(shifted, prepend=shifted[0]) / self.dt_s
        n = 2 * self.samples  # zero-padded: the inverse's lead must not wrap around the trial
        return self.alpha * np.fft.irfft(np.fft.rfft(e, n) * self._inverse, n)[: self.samples]


class LiftedLearning(TrialLearning):
    """The learnt correction of one trial, learnt by a lifted learning matrix (the map from
    e_j to u_{j+1} - u_j, designed by runtime.design.ilc_lifted)."""

    __slots__ = ("_step_matrix",)

    def __init__(self, kind: str, step_matrix: np.ndarray, samples: int, dt_s: float,
                 q_cutoff_hz: float | None = None) -> None:
        super().__init__(kind, samples, dt_s, q_cutoff_hz)
        self._step_matrix = np.asarray(step_matrix, dtype=float)

    def _step(self, e: np.ndarray) -> np.ndarray:
        return self._step_matrix @ e

    def step_matrix(self) -> np.ndarray:
        return self._step_matrix.copy()


def trial_rms_improvement(trial_rms: list[float]) -> float:
    """First trial's RMS error over the last one's."""
    if len(trial_rms) < 2 or trial_rms[-1] == 0.0:
        return math.nan
    return trial_rms[0] / trial_rms[-1]
