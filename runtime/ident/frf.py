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

Ripple, cogging and an imbalance are periodic in position and, under a periodic
excitation, repeat every period: the period-to-period spread cannot see them. With M > 1
random-phase realisations (the robust method of the best linear approximation, Pintelon
and Schoukens ch. 3) G is the mean of the realisations' estimates G_m and its variance
var(G) = sum_m |G_m - G|^2 / (M (M - 1)) holds noise and nonlinear distortion; the noise
part alone, mean_m var(G_m) / M, is kept beside it (`noise_std`). The region then has
2 (M - 1) degrees of freedom, and the sample means of the ML fit are taken over the
realisations' period means.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from runtime.errors import IdentificationError
from runtime.ident.design import Schedule


@dataclass(frozen=True)
class SampleMeans:
    """SISO data of the sample maximum-likelihood fit: per bin the period means of the
    outputs and the input, phase-aligned to the excitation, and the (co)variances of
    these means from the period-to-period spread (Pintelon and Schoukens, System
    Identification, ch. 7 and 10)."""

    y: np.ndarray  # (F, ny) complex
    u: np.ndarray  # (F,) complex
    var_y: np.ndarray  # (F, ny)
    var_u: np.ndarray  # (F,)
    cov_yu: np.ndarray  # (F, ny) complex, E[dY dU*]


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
    means: SampleMeans | None = None  # single input: what the ML fit of model (7) uses
    realisations: int = 1
    noise_std: np.ndarray | None = None  # (F, ny, nu) the noise alone, with realisations > 1

    @property
    def radius(self) -> np.ndarray:
        """Radius of the confidence circle of each entry at `level`."""
        spread_over = self.realisations if self.realisations > 1 else self.periods
        factor = np.sqrt(stats.f.ppf(self.level, 2, 2 * (spread_over - 1)))
        return self.std * factor

    def entry(self, output: str, input_: str) -> tuple[np.ndarray, np.ndarray]:
        """(response, std) of one input-output pair."""
        i, j = self.outputs.index(output), self.inputs.index(input_)
        return self.response[:, i, j], self.std[:, i, j]


def period_spectra(x: np.ndarray, schedule: Schedule, block: int, bins: np.ndarray, realisation: int = 0) -> np.ndarray:
    """(P, F) amplitude spectra of the averaged periods of `realisation` in `block` at `bins`."""
    n = schedule.samples_per_period
    starts = [schedule.period_start(block, p, realisation) for p in range(schedule.periods)]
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
    if len(schedule.signs) != len(inputs):
        raise IdentificationError(f"{len(inputs)} inputs need as many excitation blocks, "
                                  f"the run has {len(schedule.signs)}")
    if schedule.periods < 2 and schedule.realisations < 2:
        raise IdentificationError("the uncertainty needs at least 2 averaged periods, or 2 realisations")
    check_contiguous(signals["cycle"], schedule.end_cycle)
    f = bins / (schedule.samples_per_period * schedule.excitation.period_s)
    if schedule.realisations > 1:
        return _over_realisations(signals, schedule, bins, f, outputs, inputs, references)
    y, u, r = _block_spectra(signals, schedule, bins, outputs, inputs, references)
    g, std = _joint_input_output(y, u, np.conj(r)[:, :, None, :])
    means = sample_means(y[..., 0], u[:, :, 0, 0], r[..., 0]) if len(inputs) == 1 else None
    return Frf(f, g, std, _coherence(y[..., 0], r[..., 0]), schedule.periods, outputs, inputs, means=means)


def _over_realisations(signals: dict[str, np.ndarray], schedule: Schedule, bins: np.ndarray, f: np.ndarray,
                       outputs: tuple[str, ...], inputs: tuple[str, ...], references: tuple[str, ...]) -> Frf:
    """The best linear approximation: mean and spread of the realisations' estimates."""
    estimates, noise_var, period_means, coherence = [], [], [], []
    for m in range(schedule.realisations):
        y, u, r = _block_spectra(signals, schedule, bins, outputs, inputs, references, m)
        g_m, std_m = _joint_input_output(y, u, np.conj(r)[:, :, None, :])
        estimates.append(g_m)
        noise_var.append(std_m**2)
        period_means.append((y[..., 0].mean(axis=0), u[:, :, 0, 0].mean(axis=0), r[0, :, 0]))
        coherence.append(_coherence(y[..., 0], r[..., 0]))
    g_all = np.stack(estimates)
    count = len(g_all)
    g = g_all.mean(axis=0)
    std = np.sqrt(np.sum(np.abs(g_all - g) ** 2, axis=0) / (count * (count - 1)))
    # one period per realisation: no period-to-period spread, so no separate noise figure
    noise_std = np.sqrt(np.mean(noise_var, axis=0) / count) if schedule.periods > 1 else None
    means = None
    if len(inputs) == 1:  # each realisation's period means, as the samples of the ML fit
        ys, us, rs = (np.stack(column) for column in zip(*period_means))
        means = sample_means(ys, us, rs)
    return Frf(f, g, std, np.mean(coherence, axis=0), schedule.periods, outputs, inputs, means=means,
               realisations=count, noise_std=noise_std)


def sample_means(y: np.ndarray, u: np.ndarray, r: np.ndarray) -> SampleMeans:
    """Means and their (co)variances of y (P, F, ny) and u (P, F), aligned on r (P, F)."""
    align = np.exp(-1j * np.angle(r))  # Y_p R_p^* / |R_p|: the excitation's phase removed
    ya, ua = y * align[..., None], u * align
    p = len(y)
    y_mean, u_mean = ya.mean(axis=0), ua.mean(axis=0)
    dy, du = ya - y_mean, ua - u_mean
    scale = 1.0 / (p * (p - 1))  # of the mean of P periods
    return SampleMeans(y_mean, u_mean, np.sum(np.abs(dy) ** 2, axis=0) * scale,
                       np.sum(np.abs(du) ** 2, axis=0) * scale, np.sum(dy * np.conj(du)[..., None], axis=0) * scale)


def _block_spectra(signals: dict[str, np.ndarray], schedule: Schedule, bins: np.ndarray, outputs: tuple[str, ...],
                   inputs: tuple[str, ...], references: tuple[str, ...], realisation: int = 0) -> tuple[np.ndarray, ...]:
    """Per-period spectra y (P, F, ny, B), u (P, F, nu, B) and r (P, F, B) of one
    realisation; B blocks. The reference of a block is the excitation of the first motor
    excited in it."""
    blocks = range(len(schedule.signs))

    def spectra(name: str, block: int) -> np.ndarray:
        return period_spectra(signals[name], schedule, block, bins, realisation)

    def stack(names: tuple[str, ...]) -> np.ndarray:
        return np.stack([np.stack([spectra(n, b) for b in blocks], -1) for n in names], -2)

    ref_names = [references[0] if schedule.signs[b][0] else references[-1] for b in blocks]
    r = np.stack([spectra(ref_names[b], b) for b in blocks], -1)
    return stack(outputs), stack(inputs), r


def _joint_input_output(y: np.ndarray, u: np.ndarray, rc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """G = S_yr S_ur^-1 and the std of each entry from the per-period residuals."""
    s_yr, s_ur = np.mean(y * rc, axis=0), np.mean(u * rc, axis=0)
    try:
        s_ur_inv = np.linalg.inv(s_ur)
    except np.linalg.LinAlgError:
        raise IdentificationError("the inputs' cross-spectra with the excitation are singular") from None
    g = s_yr @ s_ur_inv  # (F, ny, nu)
    residual = ((y - g[None] @ u) * rc) @ s_ur_inv[None]  # (P, F, ny, nu), sums to zero over P
    p = len(y)
    if p < 2:  # one period: no spread to estimate from (the realisations' spread then serves)
        return g, np.full(g.shape, np.nan)
    return g, np.sqrt(np.sum(np.abs(residual) ** 2, axis=0) / (p * (p - 1)))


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
