"""Periodic excitation signals for identification (paper section 4.1).

Every signal is one period of N samples at the loop period T, repeated a whole number
of times, so that the DFT of each period holds the response at the excited bins
k / (N T) without leakage. Amplitudes are peak torques [N*m].

* PRBS: a maximum-length sequence of 2^n - 1 bits from a Fibonacci LFSR, each bit held
  for `divider` samples, values +-amplitude (crest factor 1).
* multisine: equal-amplitude cosines on the chosen bins with Schroeder phases
  (Schroeder 1970: phi_k = -pi k (k - 1) / F), optionally improved by the iterative
  clipping of Van der Ouderaa, Schoukens and Renneboog (1988) to a lower crest factor.
* chirp: one linear frequency sweep per period, f(t) = f0 + (f1 - f0) t / (N T).
* random-phase multisine realisations (`realisations` > 1): the same lines with phases
  drawn uniformly (seeded: realisation m always has the same), each crest-optimised; the
  spread of the FRF over realisations shows the nonlinear distortion (Pintelon and
  Schoukens, System Identification, ch. 3, the robust method of the best linear
  approximation).

Construction runs once, before a run starts; the loop only reads the finished array.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from runtime.errors import ConfigError

# feedback taps (1-based bit positions) of maximum-length LFSRs, orders 2..20
# (Xilinx XAPP 052 table; each gives a primitive polynomial)
MLS_TAPS: dict[int, tuple[int, ...]] = {
    2: (2, 1), 3: (3, 2), 4: (4, 3), 5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4),
    9: (9, 5), 10: (10, 7), 11: (11, 9), 12: (12, 6, 4, 1), 13: (13, 4, 3, 1),
    14: (14, 5, 3, 1), 15: (15, 14), 16: (16, 15, 13, 4), 17: (17, 14), 18: (18, 11),
    19: (19, 6, 2, 1), 20: (20, 17),
}
CLIPPING_ITERATIONS = 200  # iterations of the crest-factor optimisation
_BIN_SHARE = 1e-3  # a bin of a broadband signal counts as excited above this share of the peak power


@dataclass(frozen=True)
class Excitation:
    """One period of an excitation signal and the bins it excites."""

    samples_nm: np.ndarray  # (N,) float64, one period
    bins: np.ndarray  # (F,) int, excited DFT bins k in 1..N/2 - 1 (frequency k / (N T))
    period_s: float  # loop period T [s]
    kind: str
    realisations_nm: np.ndarray | None = None  # (M, N): every realisation; None: samples_nm only

    @property
    def realisations(self) -> int:
        return 1 if self.realisations_nm is None else len(self.realisations_nm)

    def realisation(self, m: int) -> np.ndarray:
        """One period of realisation m (0: `samples_nm`)."""
        return self.samples_nm if self.realisations_nm is None else self.realisations_nm[m]

    @property
    def samples_per_period(self) -> int:
        return len(self.samples_nm)

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.bins / (self.samples_per_period * self.period_s)

    @property
    def crest_factor(self) -> float:
        return crest_factor(self.samples_nm)


def crest_factor(x: np.ndarray) -> float:
    """Peak over RMS of a zero-mean signal (sqrt(2) for one sine, 1 for a PRBS)."""
    return float(np.max(np.abs(x)) / np.sqrt(np.mean(x**2)))


def mls_bits(order: int) -> np.ndarray:
    """One period (2^order - 1 bits, 0/1) of the maximum-length sequence of `order`.

    Raises:
        ConfigError: no tap table for this order.
    """
    taps = MLS_TAPS.get(order)
    if taps is None:
        raise ConfigError([f"excitation.prbs_order: {order} is not supported (allowed {min(MLS_TAPS)}..{max(MLS_TAPS)})"])
    length = (1 << order) - 1
    state = [1] * order
    bits = np.empty(length, dtype=np.int8)
    for i in range(length):
        bits[i] = state[-1]
        feedback = 0
        for tap in taps:
            feedback ^= state[tap - 1]
        state = [feedback] + state[:-1]
    return bits


def prbs(order: int, divider: int, amplitude_nm: float, period_s: float) -> Excitation:
    """PRBS of 2^order - 1 bits, each held `divider` samples: N = divider * (2^order - 1)."""
    levels = np.where(mls_bits(order) == 1, amplitude_nm, -amplitude_nm).astype(np.float64)
    samples = np.repeat(levels, divider)
    n = len(samples)
    spectrum = np.abs(np.fft.rfft(samples)) ** 2
    candidates = np.arange(1, (n + 1) // 2)
    bins = candidates[spectrum[candidates] > _BIN_SHARE * spectrum[1:].max()]
    return Excitation(samples, bins, period_s, "prbs")


def schroeder_phases(count: int) -> np.ndarray:
    """Schroeder's phases for `count` equal-amplitude lines: -pi k (k - 1) / count."""
    k = np.arange(1, count + 1)
    return -np.pi * k * (k - 1) / count


def multisine(bins: np.ndarray, samples_per_period: int, amplitude_nm: float, period_s: float,
              optimise_crest: bool = True, realisations: int = 1) -> Excitation:
    """Equal-amplitude multisine on `bins`, scaled to a peak of `amplitude_nm`: Schroeder's
    phases, or with `realisations` > 1 that many random-phase ones (seeded by their index)."""
    bins = np.asarray(bins, dtype=int)
    n = samples_per_period
    if realisations == 1:
        x = _one_multisine(schroeder_phases(len(bins)), bins, n, amplitude_nm, optimise_crest)
        return Excitation(x, bins, period_s, "multisine")
    every = np.stack([_one_multisine(random_phases(len(bins), m), bins, n, amplitude_nm, optimise_crest)
                      for m in range(realisations)])
    return Excitation(every[0], bins, period_s, "multisine", every)


def random_phases(count: int, realisation: int) -> np.ndarray:
    """Phases uniform in [0, 2 pi), the same for the same realisation index."""
    return np.random.Generator(np.random.PCG64(realisation)).uniform(0.0, 2 * np.pi, count)


def _one_multisine(phases: np.ndarray, bins: np.ndarray, n: int, amplitude_nm: float, optimise_crest: bool) -> np.ndarray:
    spectrum = np.zeros(n // 2 + 1, dtype=complex)
    spectrum[bins] = np.exp(1j * phases)
    x = np.fft.irfft(spectrum, n)
    if optimise_crest:
        x = _clip_iterations(x, bins, n)
    return x * (amplitude_nm / np.max(np.abs(x)))


def _clip_iterations(x: np.ndarray, bins: np.ndarray, n: int) -> np.ndarray:
    """Lower the crest factor: clip the peaks, keep the new phases at unit amplitude."""
    best, best_cf = x, crest_factor(x)
    for i in range(CLIPPING_ITERATIONS):
        rms = np.sqrt(np.mean(x**2))
        level = rms * max(1.0, best_cf * (0.9 + 0.1 * i / CLIPPING_ITERATIONS) - 0.1)
        spectrum = np.fft.rfft(np.clip(x, -level, level))
        phases = np.angle(spectrum[bins])
        spectrum = np.zeros(n // 2 + 1, dtype=complex)
        spectrum[bins] = np.exp(1j * phases)
        x = np.fft.irfft(spectrum, n)
        cf = crest_factor(x)
        if cf < best_cf:
            best, best_cf = x, cf
    return best.copy()


def chirp(f_start_hz: float, f_stop_hz: float, samples_per_period: int, amplitude_nm: float,
          period_s: float) -> Excitation:
    """One linear sweep per period; the bins between the two frequencies are used."""
    n = samples_per_period
    duration_s = n * period_s
    t = np.arange(n) * period_s
    # phase of a linear sweep, rounded so that one period closes on a whole number of turns
    rate = (f_stop_hz - f_start_hz) / duration_s
    phase = 2 * np.pi * (f_start_hz * t + 0.5 * rate * t**2)
    turns = f_start_hz * duration_s + 0.5 * rate * duration_s**2
    phase -= 2 * np.pi * (turns - round(turns)) * t / duration_s
    x = amplitude_nm * np.sin(phase)
    bins = np.arange(max(1, math.ceil(f_start_hz * duration_s)), math.floor(f_stop_hz * duration_s) + 1)
    bins = bins[bins < n // 2]
    return Excitation(x, bins, period_s, "chirp")


def multisine_bins(f_min_hz: float, f_max_hz: float, samples_per_period: int, period_s: float,
                   lines: str = "linear", lines_per_decade: int = 100) -> np.ndarray:
    """Excited bins between two frequencies: every bin, or about log-spaced ones.

    Raises:
        ConfigError: the band holds no bin of this period.
    """
    resolution_hz = 1.0 / (samples_per_period * period_s)
    first = max(1, math.ceil(f_min_hz / resolution_hz - 1e-9))
    last = min(samples_per_period // 2 - 1, math.floor(f_max_hz / resolution_hz + 1e-9))
    if last < first:
        raise ConfigError([f"excitation: band {f_min_hz}..{f_max_hz} Hz holds no frequency of the "
                           f"period (resolution {resolution_hz:.4g} Hz, Nyquist {0.5 / period_s:g} Hz)"])
    every = np.arange(first, last + 1)
    if lines == "linear":
        return every
    grid = np.geomspace(first, last, max(2, int(lines_per_decade * math.log10(last / first)) + 1))
    return np.unique(np.round(grid).astype(int))
