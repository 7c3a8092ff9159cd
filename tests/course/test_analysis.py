"""Loop analysis (runtime.design.analysis) against hand-derived cases and python-control."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from runtime.design.filters import notch
from runtime.design import loopmodel
from runtime.design.analysis import analyze, loop_gain
from runtime.design.analysis_result import margins
from runtime.presets import load_preset


def rigid(experiment):
    """The rig's inertias on a stiff, heavily damped shaft (its mode near 1500 rad/s, below the
    Nyquist frequency, with damping 0.7: no resonance peak), no lag, no delay, no friction."""
    return experiment.rig.plant.model_copy(update={
        "shaft_stiffness_nm_per_rad": 500.0, "shaft_damping_nm_s_per_rad": 0.5, "current_loop_lag_s": 0.0, "network_delay_s": 0.0,
        "motor_viscous_friction_nm_s_per_rad": 0.0, "load_viscous_friction_nm_s_per_rad": 0.0})


def hand_loop(kp: float, ki: float, inertia: float, dt: float, w: np.ndarray) -> np.ndarray:
    """L = (kp + ki dt z/(z-1)) (dt/J)/(z-1): the discrete PI on a ZOH-sampled rigid body,
    the torque of sample k held over [k, k+1]."""
    z = np.exp(1j * w * dt)
    return (kp + ki * dt * z / (z - 1.0)) * (dt / inertia) / (z - 1.0)


def test_a_pi_on_the_rigid_body_crosses_over_where_the_closed_form_says() -> None:
    exp = load_preset("collocated-pi", overrides=("controller.torque_filter=null",))
    plant = rigid(exp)
    dt, inertia = exp.rig.period_s, plant.motor_inertia_kg_m2 + plant.load_inertia_kg_m2
    kp, ki = exp.preset.controller.velocity.kp, exp.preset.controller.velocity.ki
    result = analyze(exp, plant)
    # the closed form's crossover, by bisection on |L| = 1 (|L| falls monotonically here)
    low, high = 1.0, 1000.0
    for _ in range(80):
        mid = math.sqrt(low * high)
        low, high = (mid, high) if abs(hand_loop(kp, ki, inertia, dt, np.array([mid]))[0]) > 1 else (low, mid)
    expected_pm = 180.0 + math.degrees(np.angle(hand_loop(kp, ki, inertia, dt, np.array([low]))[0]))
    assert result.gain_crossover_rad_s == pytest.approx(low, rel=0.005)
    assert result.phase_margin_deg == pytest.approx(expected_pm, abs=0.3)
    assert low == pytest.approx(kp / inertia, rel=0.05)  # the textbook kp/J, ki/kp far below
    assert result.stable


def test_the_loop_gain_equals_the_closed_form_on_the_rigid_body() -> None:
    exp = load_preset("collocated-pi", overrides=("controller.torque_filter=null",))
    plant = rigid(exp)
    dt = exp.rig.period_s
    w = np.geomspace(1.0, 100.0, 50)  # well below the shaft's mode, whose share grows as (w/680)^2
    spec = loopmodel.loop_spec(exp.preset, dt)
    expected = hand_loop(spec.kp, spec.ki, plant.motor_inertia_kg_m2 + plant.load_inertia_kg_m2, dt, w)
    assert_allclose(loop_gain(plant, spec, dt, w), expected, rtol=0.02)


def test_the_notch_has_no_phase_at_its_centre_and_the_depth_ratio_there() -> None:
    dt, f0, depth, width = 1e-3, 40.0, 0.02, 0.5
    block = notch(f0, depth, width, dt)
    tf = loopmodel.filter_tf(block, dt)
    value = complex(np.asarray(tf(np.exp(1j * 2 * math.pi * f0 * dt))).squeeze())
    assert abs(np.angle(value)) < 1e-6
    assert abs(value) == pytest.approx(depth / width, rel=1e-6)


@pytest.mark.parametrize("preset", ["position-cascade", "high-gain-paradox", "notch-control", "non-collocated"])
def test_margins_agree_with_python_control(preset: str) -> None:
    exp = load_preset(preset)
    result = analyze(exp)
    omega = np.geomspace(0.1, 0.999 * math.pi / exp.rig.period_s, 40000)
    spec = loopmodel.loop_spec(exp.preset, exp.rig.period_s)
    frd = control.frd(loop_gain(exp.rig.plant, spec, exp.rig.period_s, omega), omega)
    gm, pm, _sm, w_pc, w_gc, _w_sm = control.stability_margins(frd)
    assert result.phase_margin_deg == pytest.approx(pm, abs=0.2)
    assert result.gain_crossover_rad_s == pytest.approx(w_gc, rel=0.005)
    assert result.gain_margin_db == pytest.approx(20 * math.log10(gm), abs=0.1)
    assert result.phase_crossover_rad_s == pytest.approx(w_pc, rel=0.005)


def test_the_high_gain_paradox_is_predicted_before_it_runs() -> None:
    low, high = analyze(load_preset("collocated-pi")), analyze(load_preset("high-gain-paradox"))
    assert high.sensitivity_peak > 5 * low.sensitivity_peak
    assert high.flexible_mode[1] < 0.05 < low.flexible_mode[1]
    assert high.stable and high.gain_margin_db < 2.0


def test_a_loop_the_model_calls_unstable_is_called_so() -> None:
    # lab 2's gain on a model with 2 ms more delay (a model error): past the stability limit
    exp = load_preset("high-gain-paradox")
    a = analyze(exp, exp.rig.plant.model_copy(update={"network_delay_s": 0.00275}))
    assert not a.stable
    assert min(z for _, z in a.modes) < 0.0


def test_an_identification_run_gives_the_loop_that_holds_its_operating_point() -> None:
    experiment = load_preset("identify-prbs")
    a = analyze(experiment)
    assert a.covered and a.stable and "holds the operating point" in a.note
    # the PI on the rigid body J: |kp + ki/(jw)| = J w at w^2 = (kp^2 + sqrt(kp^4 + 4 J^2 ki^2)) / (2 J^2);
    # the shaft, the current loop and the delay move it by a few per cent
    v, plant = experiment.preset.controller.velocity, experiment.rig.plant
    inertia = plant.motor_inertia_kg_m2 + plant.total_load_inertia_kg_m2
    rigid = math.sqrt((v.kp ** 2 + math.sqrt(v.kp ** 4 + 4 * inertia ** 2 * v.ki ** 2)) / (2 * inertia ** 2))
    assert a.gain_crossover_rad_s == pytest.approx(rigid, rel=0.05)


def test_a_combination_no_model_holds_is_refused_not_guessed() -> None:
    a = analyze(load_preset("dob-disturbance", overrides=("mimo.type=modal", "mimo.twist_damping_nm_s_per_rad=0.1")))
    assert not a.covered and "nothing is predicted" in a.note and a.phase_margin_deg is None


def test_the_margins_of_a_known_loop() -> None:
    # L = 1/(s (s + 1)) * 2: |L| = 1 at w^4 + w^2 - 4 = 0, phase margin 180 - 90 - atan(w)
    w = np.geomspace(0.01, 100.0, 4000)
    s = 1j * w
    loop = 2.0 / (s * (s + 1.0))
    wc = math.sqrt((-1 + math.sqrt(17)) / 2)
    gm, w_pc, pm, w_gc = margins(loop, w, lambda x: 2.0 / ((1j * x) * (1j * x + 1.0)))
    assert w_gc == pytest.approx(wc, rel=1e-4)
    assert pm == pytest.approx(90.0 - math.degrees(math.atan(wc)), abs=1e-3)
    assert gm is None and w_pc is None  # the phase never reaches -180 deg


def test_analyze_command_prints_and_draws(tmp_path: Path) -> None:
    png = tmp_path / "a.png"
    out = subprocess.run([sys.executable, "-m", "runtime.cli", "analyze", "high-gain-paradox", "--png", str(png)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "phase margin" in out.stdout and "flexible mode" in out.stdout
    assert png.stat().st_size > 20_000
    refused = subprocess.run([sys.executable, "-m", "runtime.cli", "analyze", "dob-disturbance",
                              "--set", "mimo.type=modal", "--set", "mimo.twist_damping_nm_s_per_rad=0.1"],
                             capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2 and "nothing is predicted" in refused.stdout


def test_a_reader_that_leaves_early_gets_no_traceback() -> None:
    # `motionbench analyze X --json | head -1`: the pipe closes before the output is written
    reader_gone = subprocess.Popen([sys.executable, "-m", "runtime.cli", "analyze", "ilc-pd", "--json"],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    reader_gone.stdout.close()  # nobody reads: the first write that fills nothing raises EPIPE
    _, err = reader_gone.communicate(timeout=300)
    assert reader_gone.returncode == 141 and b"Traceback" not in err, err.decode()
