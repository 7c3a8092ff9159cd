"""Each excitation against its definition: spectrum, periodicity, crest factor."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from runtime.config.schema import ExcitationSettings
from runtime.errors import ConfigError
from runtime.ident.design import build_schedule, samples_per_period
from runtime.ident.excitation import (
    MLS_TAPS,
    chirp,
    crest_factor,
    mls_bits,
    multisine,
    multisine_bins,
    prbs,
    schroeder_phases,
)

T = 1e-3


@pytest.mark.parametrize("order", sorted(MLS_TAPS))
def test_mls_is_maximum_length(order: int) -> None:
    """A maximum-length sequence: 2^(n-1) ones, and a two-valued circular autocorrelation
    (L at lag 0, -1 elsewhere for +-1 levels), i.e. a flat power spectrum L + 1 off DC."""
    bits = mls_bits(order)
    length = (1 << order) - 1
    assert len(bits) == length and int(bits.sum()) == 1 << (order - 1)
    x = 2.0 * bits - 1.0
    power = np.abs(np.fft.fft(x)) ** 2
    assert_allclose(power[1:], length + 1, rtol=1e-9)
    assert power[0] == pytest.approx(1.0)


@pytest.mark.parametrize("divider", [1, 2, 5])
def test_prbs_spectrum_is_the_mls_spectrum_times_the_hold(divider: int) -> None:
    """Holding each bit d samples multiplies the DFT by sum_m exp(-j 2 pi k m / N)."""
    a, order = 0.07, 7
    e = prbs(order, divider, a, T)
    length = (1 << order) - 1
    n = divider * length
    assert e.samples_per_period == n
    assert e.crest_factor == pytest.approx(1.0)
    assert set(np.unique(e.samples_nm)) == {-a, a}
    k = np.arange(1, n // 2)
    hold = np.abs(np.exp(-2j * np.pi * np.outer(k, np.arange(divider)) / n).sum(axis=1))
    mls_power = np.where(k % length == 0, a**2, a**2 * (length + 1))
    assert_allclose(np.abs(np.fft.fft(e.samples_nm)[k]) ** 2, mls_power * hold**2, rtol=1e-6, atol=1e-9)
    assert np.all(e.bins % length != 0)  # the hold's zeros are not counted as excited


def test_multisine_has_equal_lines_on_its_bins_only() -> None:
    n, bins = 2048, multisine_bins(1.0, 150.0, 2048, T)
    assert bins[0] == 3 and bins[-1] == 307  # ceil(1 Hz * N T), floor(150 Hz * N T)
    e = multisine(bins, n, 0.1, T)
    spectrum = np.abs(np.fft.rfft(e.samples_nm))
    lines = spectrum[bins]
    assert_allclose(lines, lines[0], rtol=1e-9)
    others = np.delete(spectrum, bins)
    assert np.max(others) < 1e-9 * lines[0]
    assert np.max(np.abs(e.samples_nm)) == pytest.approx(0.1)


def test_schroeder_phases_and_the_optimised_crest_factor() -> None:
    """Schroeder's formula; its crest factor for a flat band is far below the ~sqrt(2 ln F)
    of random phases' worst cases and the clipping iterations lower it further."""
    assert_allclose(schroeder_phases(4), -np.pi * np.array([0, 2, 6, 12]) / 4)
    n, bins = 4096, multisine_bins(0.25, 200.0, 4096, T)
    schroeder = multisine(bins, n, 1.0, T, optimise_crest=False)
    optimised = multisine(bins, n, 1.0, T, optimise_crest=True)
    x = schroeder.samples_nm
    assert schroeder.crest_factor == pytest.approx(np.max(np.abs(x)) / np.sqrt(np.mean(x**2)))
    assert 1.5 < schroeder.crest_factor < 2.0
    assert optimised.crest_factor < schroeder.crest_factor - 0.15
    assert optimised.crest_factor < 1.5


def test_single_sine_crest_factor_is_sqrt2() -> None:
    e = multisine(np.array([10]), 1000, 1.0, T, optimise_crest=False)
    assert crest_factor(e.samples_nm) == pytest.approx(np.sqrt(2), rel=1e-9)


def test_log_spaced_lines() -> None:
    bins = multisine_bins(0.25, 200.0, 4096, T, "log", 50)
    ratios = bins[1:] / bins[:-1]
    assert np.all(np.diff(bins) > 0) and bins[0] == 2 and bins[-1] == 819  # 0.25 Hz > 1 / 4.096 s
    assert np.max(ratios[len(ratios) // 2:]) < 10 ** (1.5 / 50)  # about 50 lines a decade where bins allow


def test_chirp_is_periodic_and_keeps_its_power_in_the_band() -> None:
    n = 4096
    e = chirp(2.0, 100.0, n, 0.2, T)
    x = e.samples_nm
    assert crest_factor(x) == pytest.approx(np.sqrt(2), rel=0.02)
    # periodic: the sweep's phase closes on whole turns, so the next period starts smoothly
    two = np.concatenate([x, x])
    jump = abs(two[n] - two[n - 1])
    assert jump < 2 * np.pi * 100.0 * T * 0.2 * 1.05  # no larger than a step of the sweep at its end
    power = np.abs(np.fft.rfft(x)) ** 2
    assert power[e.bins].sum() / power.sum() > 0.95
    assert e.frequencies_hz[0] >= 2.0 and e.frequencies_hz[-1] <= 100.0


def settings(**changes) -> ExcitationSettings:
    data = {"signal": "multisine", "amplitude_nm": 0.1, "f_min_hz": 1.0, "f_max_hz": 100.0, "period_s": 1.024,
            "periods": 4, "transient_periods": 1, "start_s": 0.5}
    data.update(changes)
    return ExcitationSettings.model_validate(data)


def test_schedule_positions_every_averaged_period() -> None:
    s = build_schedule(settings(input="both"), T)
    assert s.samples_per_period == 1024 and s.start_cycle == 500
    assert s.signs == ((1.0, 1.0), (1.0, -1.0))
    assert s.period_start(0, 0) == 500 + 1024
    assert s.period_start(1, 0) == 500 + 5 * 1024 + 1024
    assert s.end_cycle == 500 + 2 * 5 * 1024


def test_period_must_be_whole_cycles_and_prbs_has_none() -> None:
    with pytest.raises(ConfigError, match="whole number"):
        samples_per_period(settings(period_s=1.0245), T)
    with pytest.raises(ValueError, match="remove period_s"):
        settings(signal="prbs")
    assert samples_per_period(settings(signal="prbs", period_s=None, prbs_order=9, prbs_divider=3), T) == 3 * 511
