"""Non-parametric FRF from periodic data: averaged over periods, with uncertainty.

Per period p and excited bin k the DFTs Y_p(k), U_p(k), R_p(k) of outputs, inputs
and the known excitation r are taken (scaled so that a sine of amplitude a gives a).
Closed-loop data need the joint input-output (indirect) estimate

    G(k) = S_yr(k) / S_ur(k),   S_xr = mean_p X_p R_p^*

which is unbiased because the noise is uncorrelated with r; the plain ratio
S_yu / S_uu is not, where the noise also drives u through the controller. With two
motors and B = 2 blocks of different excitation signs, S_yr and S_ur are 2x2
matrices (columns: blocks) and G = S_yr S_ur^{-1}, eq. (6).

Uncertainty comes from the period-to-period spread of the per-period residuals
E_p = (Y_p - G U_p) S_ur^{-1} R_p^*: var(G) = sum_p |E_p|^2 / (P (P - 1)). The
confidence region of level `level` is a circle of radius sigma * sqrt(F(2, 2(P - 1)))
around G (a circular complex estimate with an estimated variance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from runtime.errors import IdentificationError
from runtime.ident.design import Schedule


@dataclass(frozen=True)
class Frf:
    """An FRF matrix per frequency: outputs x inputs, with its uncertainty."""

    frequencies_hz: np.ndarray  # (F,)
    response: np.ndarray  # (F, ny, nu) complex, output unit per input unit
    std: np.ndarray  # (F, ny, nu) standard deviation of each complex entry
    coherence: np.ndarray  # (F, ny) of each output with the excitation, first block
    periods: int
    outputs: tuple[str, ...]
    inputs: tuple[str, ...]
    level: float = 0.95

    @property
    def radius(self) -> np.ndarray:
        """Radius of the confidence circle of each entry at `level`."""
        factor = np.sqrt(stats.f.ppf(self.level, 2, 2 * (self.periods - 1)))
        return self.std * factor

    def entry(self, output: str, input_: str) -> tuple[np.ndarray, np.ndarray]:
        """(response, std) of one input-output pair."""
        i, j = self.outputs.index(output), self.inputs.index(input_)
        return self.response[:, i, j], self.std[:, i, j]


def period_spectra(x: np.ndarray, schedule: Schedule, block: int, bins: np.ndarray) -> np.ndarray:
    """(P, F) amplitude spectra of the averaged periods of `block` at `bins`."""
    n = schedule.samples_per_period
    starts = [schedule.period_start(block, p) for p in range(schedule.periods)]
    if starts[-1] + n > len(x):
        raise IdentificationError(f"the recording ends at cycle {len(x)}, before the excitation's last "
                                  f"period ({starts[-1] + n}); did the run stop early?")
    segments = np.stack([x[s:s + n] for s in starts])
    return np.fft.rfft(segments, axis=1)[:, bins] * (2.0 / n)


def estimate(signals: dict[str, np.ndarray], schedule: Schedule, bins: np.ndarray,
             outputs: tuple[str, ...], inputs: tuple[str, ...], references: tuple[str, ...]) -> Frf:
    """Joint input-output FRF of `outputs` per `inputs`, using the recorded `references`.

    There must be as many blocks of the schedule as inputs (1 for SISO, 2 for 2x2).
    Raises:
        IdentificationError: too few periods, missing cycles or a singular design.
    """
    blocks = len(schedule.signs)
    if blocks != len(inputs):
        raise IdentificationError(f"{len(inputs)} inputs need as many excitation blocks, the run has {blocks}")
    if schedule.periods < 2:
        raise IdentificationError("the uncertainty needs at least 2 averaged periods")
    check_contiguous(signals["cycle"], schedule.end_cycle)
    # spec[name][b] : (P, F)
    spec = {name: [period_spectra(signals[name], schedule, b, bins) for b in range(blocks)]
            for name in {*outputs, *inputs, *references}}
    r = [spec[references[0] if schedule.signs[b][0] else references[-1]][b] for b in range(blocks)]
    y = np.stack([np.stack([spec[o][b] for b in range(blocks)], -1) for o in outputs], -2)  # (P, F, ny, B)
    u = np.stack([np.stack([spec[i][b] for b in range(blocks)], -1) for i in inputs], -2)  # (P, F, nu, B)
    rc = np.conj(np.stack(r, -1))[:, :, None, :]  # (P, F, 1, B)
    s_yr, s_ur = np.mean(y * rc, axis=0), np.mean(u * rc, axis=0)
    try:
        s_ur_inv = np.linalg.inv(s_ur)
    except np.linalg.LinAlgError:
        raise IdentificationError("the inputs' cross-spectra with the excitation are singular") from None
    g = s_yr @ s_ur_inv  # (F, ny, nu)
    residual = ((y - g[None] @ u) * rc) @ s_ur_inv[None]  # (P, F, ny, nu)
    p = schedule.periods
    std = np.sqrt(np.sum(np.abs(residual) ** 2, axis=0) / (p * (p - 1)))
    coherence = _coherence(y[..., 0], r[0])
    f = bins / (schedule.samples_per_period * schedule.excitation.period_s)
    return Frf(f, g, std, coherence, p, outputs, inputs)


def _coherence(y: np.ndarray, r: np.ndarray) -> np.ndarray:
    """|S_yr|^2 / (S_yy S_rr) over the periods, per bin and output; y (P, F, ny), r (P, F)."""
    s_yr = np.mean(y * np.conj(r)[..., None], axis=0)
    s_yy = np.mean(np.abs(y) ** 2, axis=0)
    s_rr = np.mean(np.abs(r) ** 2, axis=0)[..., None]
    return np.abs(s_yr) ** 2 / (s_yy * s_rr)


def naive_ratio(y: np.ndarray, u: np.ndarray) -> np.ndarray:
    """S_yu / S_uu from (P, F) period spectra: biased on closed-loop data (for comparison)."""
    return np.sum(y * np.conj(u), axis=0) / np.sum(np.abs(u) ** 2, axis=0)


def check_contiguous(cycles: np.ndarray, end_cycle: int) -> None:
    """The recording must hold every cycle from 0 up to the end of the excitation."""
    if len(cycles) < end_cycle:
        raise IdentificationError(f"the recording holds {len(cycles)} cycles, the excitation needs {end_cycle}")
    expected = np.arange(end_cycle)
    if not np.array_equal(cycles[:end_cycle], expected):
        missing = int(np.flatnonzero(cycles[:end_cycle] != expected)[0])
        raise IdentificationError(f"the recording misses cycles from cycle {missing} on: rows were dropped")
