"""The FRF estimators on data from the real simulator backend, driven in closed loop here.

Closed-loop bias: with measurement noise n fed back through a P controller C (u = r - C y_m),
the plain ratio S_yu / S_uu tends to G - C* s2 / (S (|R|^2 + |C|^2 s2)), i.e. a share
rho = |C|^2 s2 / (|R|^2 + |C|^2 s2) of the way from G to -1/C, whatever the number of
periods (s2: the noise power per bin). The joint input-output estimate S_yr / S_ur does not.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from runtime.backends.base import Sensors
from runtime.backends.sim import SimBackend
from runtime.config.schema import ExcitationSettings, Rig
from runtime.errors import IdentificationError
from runtime.ident.design import Schedule, build_schedule
from runtime.ident.frf import estimate, naive_ratio, period_spectra
from runtime.ident.models import two_mass_response

PRESETS = Path(__file__).resolve().parents[2] / "presets"
OUTPUTS = ("motor.velocity_rad_s", "load.velocity_rad_s")


def noisy_rig(sigma_rad_s: float, seed: int = 3) -> Rig:
    data = yaml.safe_load((PRESETS / "rigs" / "sim-paper.yaml").read_text())
    data["sim"] = {"noise": {"velocity_rad_s": sigma_rad_s}, "seed": seed}
    return Rig.model_validate(data)


def schedule(**changes) -> tuple[ExcitationSettings, Schedule]:
    data = {"signal": "multisine", "amplitude_nm": 0.008, "f_min_hz": 2.0, "f_max_hz": 50.0, "period_s": 0.512,
            "periods": 40, "transient_periods": 1, "input": "motor"}
    data.update(changes)
    settings = ExcitationSettings.model_validate(data)
    return settings, build_schedule(settings, 1e-3)


def closed_loop(rig: Rig, sch: Schedule, kp: float) -> dict[str, np.ndarray]:
    """Run the simulator under u_m = -kp * measured motor velocity + excitation (and the
    load motor's excitation, open loop); record what an identification run records."""
    backend, s = SimBackend(rig), Sensors()
    backend.open()
    backend.enable()
    n, ex, period = sch.end_cycle, sch.excitation.samples_nm, sch.samples_per_period
    rec = {name: np.zeros(n) for name in (*OUTPUTS, "motor.torque_cmd_nm", "load.torque_cmd_nm",
                                          "excitation.motor_nm", "excitation.load_nm")}
    for k in range(n):
        backend.read(s)
        rec["motor.velocity_rad_s"][k], rec["load.velocity_rad_s"][k] = s.motor_velocity_rad_s, s.load_velocity_rad_s
        j = k - sch.start_cycle
        sign_m, sign_l = sch.signs[min(j // sch.block_cycles, len(sch.signs) - 1)] if j >= 0 else (0.0, 0.0)
        r = ex[j % period] if j >= 0 else 0.0
        rec["excitation.motor_nm"][k], rec["excitation.load_nm"][k] = sign_m * r, sign_l * r
        u_m = -kp * s.motor_velocity_rad_s + sign_m * r
        rec["motor.torque_cmd_nm"][k], rec["load.torque_cmd_nm"][k] = u_m, sign_l * r
        backend.write(u_m, sign_l * r)
    backend.close()
    rec["cycle"] = np.arange(n, dtype=float)
    return rec


def test_joint_input_output_estimate_is_unbiased_where_the_plain_ratio_is_not() -> None:
    sigma, kp = 0.5, 0.03
    rig = noisy_rig(sigma)
    _, sch = schedule()
    data = closed_loop(rig, sch, kp)
    bins = sch.excitation.bins
    frf = estimate(data, sch, bins, OUTPUTS, ("motor.torque_cmd_nm",), ("excitation.motor_nm",))
    true = two_mass_response(rig.plant, rig.period_s, 2 * np.pi * frf.frequencies_hz, rig.sim.bending_modes)[:, 0, 0]
    y = period_spectra(data["motor.velocity_rad_s"], sch, 0, bins)
    u = period_spectra(data["motor.torque_cmd_nm"], sch, 0, bins)
    naive = naive_ratio(y, u)
    toward = -1.0 / kp - true  # the direction of the bias

    def share(estimate_: np.ndarray) -> float:
        return float(np.mean(np.real((estimate_ - true) / toward)))

    n = sch.samples_per_period
    line = np.abs(np.fft.rfft(sch.excitation.samples_nm)[bins]) * 2 / n
    noise_power = 4 * sigma**2 / n  # of the 2/N-scaled DFT of white noise
    rho = np.mean(kp**2 * noise_power / (line**2 + kp**2 * noise_power))
    assert rho > 0.3  # the experiment is made so that the bias is large
    assert share(naive) == pytest.approx(rho, abs=0.08)
    assert abs(share(frf.response[:, 0, 0])) < 0.05
    inside = np.abs(frf.response[:, 0, 0] - true) <= frf.radius[:, 0, 0]
    assert inside.mean() >= 0.85  # 95 % bounds; 23 of 24 bins in this seed


def test_two_by_two_frf_of_eq_6_matches_the_simulator() -> None:
    rig = noisy_rig(0.01)
    _, sch = schedule(input="both", amplitude_nm=0.05, periods=4, f_max_hz=200.0)
    data = closed_loop(rig, sch, 0.01)
    inputs, refs = ("motor.torque_cmd_nm", "load.torque_cmd_nm"), ("excitation.motor_nm", "excitation.load_nm")
    frf = estimate(data, sch, sch.excitation.bins, OUTPUTS, inputs, refs)
    true = two_mass_response(rig.plant, rig.period_s, 2 * np.pi * frf.frequencies_hz, rig.sim.bending_modes)
    assert frf.response.shape == (len(sch.excitation.bins), 2, 2)
    # reciprocity of eq. (1): the two off-diagonal estimates agree within their bounds
    apart = np.abs(frf.response[:, 1, 0] - frf.response[:, 0, 1])
    assert np.mean(apart <= frf.radius[:, 1, 0] + frf.radius[:, 0, 1]) >= 0.9
    err = np.abs(frf.response - true) / np.abs(true)
    assert np.median(err[frf.frequencies_hz < 60.0]) < 0.01  # above the resonance the off-diagonal sink into noise
    inside = np.abs(frf.response - true) <= frf.radius
    assert inside.mean() >= 0.85


def test_missing_cycles_are_refused() -> None:
    rig = noisy_rig(0.01)
    _, sch = schedule(periods=2)
    data = closed_loop(rig, sch, 0.01)
    data["cycle"][1000] += 1
    with pytest.raises(IdentificationError, match="misses cycles from cycle 1000"):
        estimate(data, sch, sch.excitation.bins, OUTPUTS, ("motor.torque_cmd_nm",), ("excitation.motor_nm",))
    short = {k: v[:-10] for k, v in data.items()}
    with pytest.raises(IdentificationError, match="excitation needs"):
        estimate(short, sch, sch.excitation.bins, OUTPUTS, ("motor.torque_cmd_nm",), ("excitation.motor_nm",))


def test_sample_means_give_the_same_frf_and_its_variance() -> None:
    """Y/U of the period means is the joint input-output estimate, and the first-order
    variance of that ratio from the means' (co)variances is the FRF's."""
    rig = noisy_rig(0.2)
    _, sch = schedule(periods=8, amplitude_nm=0.02)
    data = closed_loop(rig, sch, 0.03)
    frf = estimate(data, sch, sch.excitation.bins, OUTPUTS, ("motor.torque_cmd_nm",), ("excitation.motor_nm",))
    m = frf.means
    g = frf.response[:, :, 0]
    np.testing.assert_allclose(m.y / m.u[:, None], g, rtol=1e-9)
    var = (m.var_y + np.abs(g) ** 2 * m.var_u[:, None] - 2 * np.real(np.conj(g) * m.cov_yu)) / np.abs(m.u[:, None]) ** 2
    np.testing.assert_allclose(np.sqrt(var), frf.std[:, :, 0], rtol=1e-6)
