"""The excitation in the cycle: the chain adds the precomputed period to the chosen motor,
records it, keeps the schedule, and the preset is refused with clear lines when wrong."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from runtime import channels as ch
from runtime.backends.base import Sensors
from runtime.errors import ConfigError
from runtime.experiment import ExperimentChain
from runtime.ident.design import build_schedule
from runtime.presets import load_preset

SHORT = ("excitation.periods=2", "excitation.period_s=0.512", "excitation.realisations=1", "duration_s=3.0")


def run_chain(preset: str, overrides: tuple[str, ...], cycles: int) -> tuple[np.ndarray, np.ndarray, ExperimentChain]:
    """(torques (cycles, 2), rows (cycles, channels)) of the chain at rest, 20 rad/s measured."""
    exp = load_preset(preset, overrides=overrides)
    chain = ExperimentChain(exp)
    s = Sensors()
    s.motor_velocity_rad_s = 20.0
    chain.start(s)
    row = __import__("array").array("d", [0.0] * len(ch.CHANNELS))
    torques, rows = np.zeros((cycles, 2)), np.zeros((cycles, len(ch.CHANNELS)))
    for k in range(cycles):
        torques[k] = chain.step(k * exp.rig.period_s, s, row)
        rows[k] = row
    return torques, rows, chain


def test_the_excitation_is_added_to_the_motor_on_schedule() -> None:
    exp = load_preset("identify-multisine", overrides=SHORT)
    sch = build_schedule(exp.preset.excitation, exp.rig.period_s)
    n = sch.end_cycle + 100
    torques, rows, _ = run_chain("identify-multisine", SHORT, n)
    added = torques[:, 0] - rows[:, ch.CTRL_OUT]
    expected = np.zeros(n)
    k = np.arange(sch.start_cycle, sch.end_cycle)
    expected[k] = sch.excitation.samples_nm[(k - sch.start_cycle) % sch.samples_per_period]
    np.testing.assert_allclose(added, expected, atol=1e-15)
    np.testing.assert_array_equal(rows[:, ch.EXC_MOTOR], expected)
    assert np.all(torques[:, 1] == 0.0) and np.all(rows[:, ch.EXC_LOAD] == 0.0)


def test_random_phase_realisations_are_played_one_after_the_other() -> None:
    """Three realisations of 1 transient + 2 periods: each period of realisation m is
    realisation m's signal, and the realisations differ (random phases, same lines)."""
    overrides = ("excitation.periods=2", "excitation.period_s=0.256", "excitation.f_min_hz=3.90625",
                 "excitation.realisations=3", "duration_s=3.5")
    exp = load_preset("identify-multisine", overrides=overrides)
    sch = build_schedule(exp.preset.excitation, exp.rig.period_s)
    n = sch.samples_per_period
    assert sch.realisations == 3 and sch.end_cycle == sch.start_cycle + 3 * 3 * n
    torques, rows, _ = run_chain("identify-multisine", overrides, sch.end_cycle + 10)
    played = rows[:, ch.EXC_MOTOR]
    for m in range(3):
        signal = sch.excitation.realisation(m)
        for period in (-1, 0, 1):  # the transient period too
            start = sch.period_start(0, period, m) if period >= 0 else sch.period_start(0, 0, m) - n
            np.testing.assert_array_equal(played[start:start + n], signal)
    assert np.all(played[sch.end_cycle:] == 0.0)
    spectra = [np.fft.rfft(sch.excitation.realisation(m))[sch.excitation.bins] for m in range(3)]
    np.testing.assert_allclose(np.abs(spectra[1]) / np.abs(spectra[1]).mean(),
                               np.abs(spectra[0]) / np.abs(spectra[0]).mean(), rtol=0.35)  # same lines, flat
    assert np.abs(np.angle(spectra[1] / spectra[0])).mean() > 1.0  # phases unrelated (pi/2 on average)


def test_both_motors_follow_the_two_block_design() -> None:
    overrides = (*SHORT, "excitation.input=both", "duration_s=5.0")
    exp = load_preset("identify-multisine", overrides=overrides)
    sch = build_schedule(exp.preset.excitation, exp.rig.period_s)
    torques, rows, _ = run_chain("identify-multisine", overrides, sch.end_cycle)
    first, second = sch.period_start(0, 0), sch.period_start(1, 0)
    n = sch.samples_per_period
    np.testing.assert_array_equal(torques[first:first + n, 1], rows[first:first + n, ch.EXC_MOTOR])
    np.testing.assert_array_equal(torques[second:second + n, 1], -rows[second:second + n, ch.EXC_MOTOR])


def test_open_loop_applies_only_the_excitation() -> None:
    torques, rows, _ = run_chain("identify-multisine", (*SHORT, "excitation.loop=open"), 2000)
    np.testing.assert_array_equal(torques[:, 0], rows[:, ch.EXC_MOTOR])
    assert np.any(rows[:, ch.CTRL_OUT] != 0.0)  # the controller still runs, for the record


def test_the_cycle_keeps_no_memory_per_step() -> None:
    exp = load_preset("identify-multisine")
    chain = ExperimentChain(exp)
    s = Sensors()
    chain.start(s)
    row = __import__("array").array("d", [0.0] * len(ch.CHANNELS))
    for k in range(2000):  # warm up: every code path taken once
        chain.step(k * 1e-3, s, row)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for k in range(2000, 22000):
        chain.step(k * 1e-3, s, row)
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    assert grown < 1024  # bytes over 20000 cycles: nothing is kept per cycle


@pytest.mark.parametrize(("override", "message"), [
    ("duration_s=10.0", "duration_s: 10.0 s is shorter than the excitation, which needs 50.152 s"),
    ("excitation.period_s=4.0965", "excitation.period_s: 4.0965 s must be a whole number"),
    ("excitation.amplitude_nm=0.4", "excitation.amplitude_nm: 0.4 must stay below the torque limit 0.3"),
    ("excitation.f_max_hz=600.0", "excitation.f_max_hz: 600.0 must be below Nyquist, 500 Hz"),
    ("kind=velocity", "an 'excitation' section needs kind 'identify'"),
    ("excitation.input=load", "excitation: input 'load' needs loop 'open' (or input 'both' in closed loop)"),
    ("excitation.signal=sine", "excitation.signal: Input should be 'prbs', 'multisine' or 'chirp'"),
])
def test_bad_identification_presets_are_refused_with_file_and_field(override: str, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_preset("identify-multisine", overrides=(override,))
    text = "\n".join(info.value.problems)
    assert "identify-multisine.yaml" in text and message in text
