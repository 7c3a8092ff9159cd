"""Plug-in repetitive control: the update law, its memory and its refusal of bad periods."""

from __future__ import annotations

import numpy as np
import pytest

import cmath
import math

from runtime.blocks.repetitive import HarmonicCanceller, RepetitiveController


def test_update_law_against_a_direct_evaluation() -> None:
    n, kr, lead = 20, 0.3, 2
    rc = RepetitiveController(n, kr, lead, 0.001)
    rc.start()
    e = np.sin(np.arange(200) * 2 * np.pi / n) + 0.1 * np.cos(np.arange(200) * 0.7)
    v = np.zeros(200)
    q = (0.25, 0.5, 0.25)
    for k in range(200):
        out = rc.update(float(e[k]))
        expected = sum(q[i + 1] * ((v[k - n + i] if k - n + i >= 0 else 0.0)
                                   + kr * (e[k - n + lead + i] if k - n + lead + i >= 0 else 0.0)) for i in (-1, 0, 1))
        v[k] = expected
        assert out == pytest.approx(expected, abs=1e-12)


def test_a_constant_periodic_error_is_integrated_period_after_period() -> None:
    """With no plant in the loop, each period adds kr * e (Q passes a constant exactly)."""
    rc = RepetitiveController(10, 0.5, 0, 0.001)
    rc.start()
    outputs = [rc.update(1.0) for _ in range(65)]
    assert outputs[0] == 0.0  # nothing learnt before one period has passed
    # away from the start-up edge (which Q spreads a little each period) each period adds kr
    assert outputs[34] - outputs[24] == pytest.approx(0.5, abs=1e-12)
    assert max(abs(outputs[k + 10] - outputs[k] - 0.5) for k in range(40, 55)) < 0.02


def test_off_until_started() -> None:
    rc = RepetitiveController(10, 0.5, 0, 0.001)
    assert all(rc.update(1.0) == 0.0 for _ in range(30))


def test_bad_settings() -> None:
    with pytest.raises(ValueError, match="at least 4"):
        RepetitiveController(2, 0.5, 0, 0.001)
    with pytest.raises(ValueError, match="lead"):
        RepetitiveController(10, 0.5, 9, 0.001)


def test_harmonic_canceller_converges_through_any_loop_phase() -> None:
    """A loop that is a complex gain S at each harmonic (phase +60 and -120 deg): with the
    inverse of S the cancelling torque converges to -D at both harmonics."""
    dt, w0 = 0.001, 2 * math.pi
    gains = {1: 20 * cmath.exp(1j * math.radians(60)), 24: 4 * cmath.exp(-1j * math.radians(120))}
    d = {1: 0.004, 24: 0.002}
    hc = HarmonicCanceller(list(gains), w0, list(gains.values()), 0.01, dt)
    hc.start()
    errors = []
    for k in range(8000):
        t = k * dt
        # e = -Re(S_h (U_h + D_h) e^{j h w0 t}) summed, with U_h the canceller's phasors
        e = -sum((gains[h] * (complex(hc._re[i], hc._im[i]) + d[h]) * cmath.exp(1j * h * w0 * t)).real
                 for i, h in enumerate(gains))
        errors.append(e)
        hc.update(e)
    assert max(abs(v) for v in errors[:300]) > 0.03  # the disturbance is felt at first
    assert max(abs(v) for v in errors[-1000:]) < 1e-4
