"""The loop analysis of the state-space controllers (issue 14, labs 8 and 8b;
runtime.design.analysis_statespace) against independent constructions: the blocks
themselves, the design's own poles (separation principle), python-control's margins, the
margin read back as the gain that destabilises the loop, and the robust design's checks."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace
from functools import lru_cache

import control
import numpy as np
import pytest
from scipy.optimize import brentq

from runtime.blocks.statespace import StateSpaceController
from runtime.config.load import Experiment
from runtime.config.schema import DisturbanceObserverSpec
from runtime.course import lessons
from runtime.course.robust import robust_metric
from runtime.design import analysis_statespace as ss
from runtime.design import loopmodel
from runtime.design.analysis import analyze, format_analysis
from runtime.design.predicted import plant2_ss
from runtime.design.preview import PREVIEW_POINTS, figures
from runtime.design.reducedobserver import reduced_closed_loop_poles, reduced_observer_state_feedback
from runtime.design.robust import design_robust, discrete_closed_loop_poles
from runtime.design.statefeedback import (closed_loop_poles, design_state_feedback, discrete_poles,
                                          observer_state_feedback)
from runtime.presets import load_preset

STATE_FEEDBACK = [(), ("state_feedback.observer=reduced",), ("state_feedback.type=poles",)]


@lru_cache(maxsize=None)
def experiment(preset: str, *overrides: str) -> Experiment:
    return load_preset(preset, "sim-paper", overrides)


@lru_cache(maxsize=None)
def analysis(preset: str, *overrides: str):
    return analyze(experiment(preset, *overrides), points=600)


def design_poles(e: Experiment) -> np.ndarray:
    model, k, l = design_state_feedback(e)
    return closed_loop_poles(model, k, l) if l.shape[0] == 7 else reduced_closed_loop_poles(model, k, l)


def loop_poles(e: Experiment, plant=None, input_gain: float = 1.0) -> np.ndarray:
    """Poles of the analysis' closed loop, the plant's motor input scaled by input_gain."""
    dt = e.rig.period_s
    p = plant2_ss(plant or e.rig.plant, dt)
    p = control.ss(p.A, np.asarray(p.B) * np.array([[input_gain, 1.0]]), p.C, p.D, dt)
    return np.linalg.eigvals(np.asarray(ss.closed_loop(p, ss.controller(e)).A))


def assert_same_poles(got: np.ndarray, want: np.ndarray, tol: float) -> None:
    """Equal as multisets: each wanted pole matched to its own nearest computed one."""
    assert len(got) == len(want)
    left = list(got)
    for pole in sorted(want, key=abs):
        i = int(np.argmin([abs(p - pole) for p in left]))
        assert abs(left[i] - pole) < tol, (pole, left[i])
        left.pop(i)


@pytest.mark.parametrize("overrides", STATE_FEEDBACK)
def test_state_feedback_closed_loop_has_the_designs_poles(overrides: tuple[str, ...]) -> None:
    """Separation principle: on its design plant the loop's poles are the regulator's
    eig(Ac - Bc K) and the observer's, plus the plant states the design leaves out: both
    rigid positions (z = 1), the load drive's current lag exp(-dt/tau) and its command in
    flight (z = 0). The tolerance is that of a double pole at z = 0 (the reduced design has
    one next to the load drive's): rounding of 1e-13 moves it by its square root."""
    e = experiment("lqr-observer", *overrides)
    lag = math.exp(-e.rig.period_s / e.rig.plant.current_loop_lag_s)
    want = np.concatenate([design_poles(e), [1.0, 1.0, lag, 0.0]])
    assert_same_poles(loop_poles(e), want, tol=1e-6)


def test_pole_placement_poles_are_where_the_preset_places_them() -> None:
    e = experiment("lqr-observer", "state_feedback.type=poles")
    placed = discrete_poles(e.preset.state_feedback.poles, e.rig.period_s)
    got = list(loop_poles(e))
    for pole in placed:
        assert min(abs(p - pole) for p in got) < 1e-8, pole


def test_on_another_plant_the_poles_are_no_longer_the_designs() -> None:
    """The same check fails where it should: the design on the rig, run on a shaft 20 % stiffer."""
    e = experiment("lqr-observer")
    stiff = e.rig.plant.model_copy(update={"shaft_stiffness_nm_per_rad": 1.2 * e.rig.plant.shaft_stiffness_nm_per_rad})
    lag = math.exp(-e.rig.period_s / e.rig.plant.current_loop_lag_s)
    with pytest.raises(AssertionError):
        assert_same_poles(loop_poles(e, stiff), np.concatenate([design_poles(e), [1.0, 1.0, lag, 0.0]]), tol=1e-6)


def _with_block(e: Experiment, law) -> tuple[np.ndarray, np.ndarray]:
    """(the block's torque, the analysis' closed loop's) per cycle: the block stepped in
    plain floats against the exact plant, a velocity step (below the clamp) then a load step."""
    dt, cycles = e.rig.period_s, 600
    plant = plant2_ss(e.rig.plant, dt)
    a, b, c = (np.asarray(m) for m in (plant.A, plant.B, plant.C))
    r, load = np.zeros(cycles), np.zeros(cycles)
    r[20:], load[300:] = 0.05, 0.01
    x, torque = np.zeros(a.shape[0]), np.zeros(cycles)
    for i in range(cycles):
        y = c @ x
        torque[i] = law(r[i], y)
        x = a @ x + b @ np.array([torque[i], load[i]])
    closed = ss.closed_loop(plant, ss.controller(e))
    u = np.vstack([r, np.zeros(cycles), load])
    model = np.asarray(control.forced_response(closed, T=np.arange(cycles) * dt, U=u).outputs)[4]
    return torque, model


@pytest.mark.parametrize("overrides", STATE_FEEDBACK[:2])
def test_the_state_feedback_system_is_the_block(overrides: tuple[str, ...]) -> None:
    """The controller's system in the loop, against the block itself: equal torques."""
    e = experiment("lqr-observer", *overrides)
    model, k, l = design_state_feedback(e)
    block = (observer_state_feedback(model, k, l, 1e9) if l.shape[0] == 7
             else reduced_observer_state_feedback(model, k, l, 1e9))
    block.reset(0.0)
    got, want = _with_block(e, lambda r, y: block.update(float(r), float(y[0])))
    assert np.max(np.abs(got)) > 0.05
    np.testing.assert_allclose(want, got, rtol=1e-9, atol=1e-12)


@pytest.mark.slow
def test_the_robust_system_is_the_block() -> None:
    e = experiment("hinf-mixed")
    k = design_robust(e).discrete
    block = StateSpaceController(k.A, k.B, k.C, float(np.asarray(k.D).ravel()[0]), 1e9, None)
    got, want = _with_block(e, lambda r, y: block.update(float(r - y[1])))
    assert np.max(np.abs(got)) > 0.001
    np.testing.assert_allclose(want, got, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("preset", ["lqr-observer", pytest.param("hinf-mixed", marks=pytest.mark.slow)])
def test_margins_agree_with_python_control_and_the_gain_margin_is_the_destabilising_gain(preset: str) -> None:
    e, a = experiment(preset), analysis(preset)
    dt = e.rig.period_s
    feedback = ss.feedback_part(ss.controller(e))
    # (its gain margin is not compared: on lab 8's loop python-control reports 0.993 at
    # 248 rad/s, where the phase of L is +70 deg; the destabilising gain below checks ours)
    _, pm, _, _, w_gc, _ = control.stability_margins(-control.series(loopmodel.plant_ss(e.rig.plant, dt), feedback))
    assert a.phase_margin_deg == pytest.approx(pm, rel=1e-4)
    assert a.gain_crossover_rad_s == pytest.approx(w_gc, rel=1e-4)
    gain = 10.0 ** (a.gain_margin_db / 20.0)  # the motor's torque that much larger puts L through -1
    assert loopmodel.is_stable(loop_poles(e, input_gain=gain * (1.0 - 1e-3)))
    assert not loopmodel.is_stable(loop_poles(e, input_gain=gain * (1.0 + 1e-3)))


def test_lab_8_lqg_loop_is_fragile_at_the_plant_input() -> None:
    """LQR + Kalman has no guaranteed margins (Doyle 1978): the preset's fast observer leaves
    2.7 deg and 0.4 dB at the torque input, Ms 23, though every mode is damped 0.5 or more."""
    a = analysis("lqr-observer")
    assert a.stable and a.sensitivity_peak > 20.0 and a.phase_margin_deg < 3.0 and a.gain_margin_db < 0.5
    design_damping = lessons._state_feedback_damping(experiment("lqr-observer"))  # noqa: SLF001 - the lesson's figure
    assert min(z for _, z in a.modes) == pytest.approx(design_damping, rel=1e-9)
    assert a.flexible_mode[0] == pytest.approx(511.0, rel=0.01) and a.flexible_mode[1] > 0.5


def drive_loop_sensitivity_peak(e: Experiment) -> float:
    """max |1 / (1 + G K)| of the synthesis on the exact plant's torque -> w_m, built directly
    (the drive's velocity, no filter): another construction of lab 8b's loop."""
    design, dt = design_robust(e), e.rig.period_s
    loop = loopmodel.plant_ss(e.rig.plant, dt)[1, 0] * design.discrete
    omega = np.logspace(-2, math.log10(math.pi / dt), 4000)
    return float(np.max(np.abs(1.0 / (1.0 + np.asarray(loop(np.exp(1j * omega * dt))).ravel()))))


@pytest.mark.slow
def test_robust_analysis_is_the_designs_own_check() -> None:
    """Ms and the least damping of the analysis are those of the synthesis closed directly on
    the exact plant (runtime.design.robust.discrete_closed_loop_poles), and the lesson's."""
    e, a = experiment("hinf-mixed"), analysis("hinf-mixed")
    assert a.sensitivity_peak == pytest.approx(drive_loop_sensitivity_peak(e), rel=1e-3)
    assert robust_metric("robust_sensitivity_peak", e) == pytest.approx(drive_loop_sensitivity_peak(e), rel=1e-9)
    minimal = discrete_closed_loop_poles(e.rig.plant, design_robust(e))
    got = loop_poles(e)
    assert all(min(abs(got - p)) < 1e-9 for p in minimal)
    least = min(-np.log(p).real / abs(np.log(p)) for p in minimal.astype(complex) if p.imag > 1e-9)
    assert min(z for _, z in a.modes) == pytest.approx(least, rel=1e-9)
    assert robust_metric("robust_min_damping", e) == pytest.approx(least, rel=1e-9)
    assert a.phase_margin_deg == pytest.approx(51.2, abs=0.1) and a.sensitivity_peak < 2.0  # the asked M


@pytest.mark.slow
def test_lab_8b_design_figures_judge_the_loop_that_runs() -> None:
    """With the encoder's velocity in the loop (a filtered difference, a lag the synthesis
    did not see) Ms rises from 1.59 to 1.79: the lesson's figure says so (it judged the
    drive's loop whatever the preset ran, before)."""
    e = experiment("hinf-mixed", "controller.velocity_source.type=encoder")
    a = analysis("hinf-mixed", "controller.velocity_source.type=encoder")
    assert a.sensitivity_peak == pytest.approx(1.79, abs=0.01)
    assert robust_metric("robust_sensitivity_peak", e) == pytest.approx(a.sensitivity_peak, rel=1e-3)
    assert robust_metric("robust_sensitivity_peak", e) > 1.1 * drive_loop_sensitivity_peak(e)
    assert robust_metric("robust_min_damping", e) == pytest.approx(min(z for _, z in a.modes), rel=1e-9)


def test_lab_8_bandwidth_is_where_the_reference_response_falls_3_db() -> None:
    """The -3 dB point of r -> w_m solved on the closed loop itself (the integrator makes its
    low-frequency gain 1): the analysis' bandwidth is it, to its grid's step (0.5 %)."""
    e = experiment("lqr-observer")
    a = analyze(e)  # the default 2000 points: the grid's ratio is (pi/dt / 0.1)^(1/2000) = 1.0052
    dt = e.rig.period_s
    closed = ss.closed_loop(plant2_ss(e.rig.plant, dt), ss.controller(e))

    def gain(w: float) -> float:
        return abs(complex(np.asarray(closed[1, 0](np.exp(1j * w * dt))).squeeze()))

    assert gain(0.1) == pytest.approx(1.0, abs=1e-4)
    w3 = brentq(lambda w: gain(w) - gain(0.1) / math.sqrt(2.0), 1.0, 1.1 * a.bandwidth_rad_s)
    assert w3 <= a.bandwidth_rad_s <= 1.0052 * w3
    assert w3 == pytest.approx(79.3, abs=0.5)


@pytest.mark.parametrize("preset, largest_step", [("lqr-observer", 0.26), ("hinf-mixed", 5.17)])
def test_the_reference_step_the_torque_limit_clamps(preset: str, largest_step: float) -> None:
    """LQR kicks (K_wm + K_wl) = 1.92 N*m per rad/s of reference step at once: 0.5 N*m / 1.92."""
    a = analysis(preset)
    assert a.largest_linear_step == pytest.approx(largest_step, rel=0.01)
    assert f"clamps reference steps above {largest_step:.3g} rad/s" in format_analysis(a)


@pytest.mark.parametrize("preset", ["lqr-observer", "hinf-mixed"])
def test_the_tune_preview_gives_the_numbers(preset: str) -> None:
    shown = figures(analyze(experiment(preset), points=PREVIEW_POINTS))
    assert shown["covered"] and shown["stable"]
    for key in ("gain_margin_db", "phase_margin_deg", "sensitivity_peak", "gain_crossover_rad_s"):
        assert shown[key] is not None and math.isfinite(shown[key]), key
    assert 0.0 < shown["flexible_mode"]["damping"] < 1.0


def test_a_combination_the_model_does_not_hold_is_refused() -> None:
    """State feedback with a DOB on its torque: not this model's loop, so no numbers."""
    e = experiment("lqr-observer")
    dob = DisturbanceObserverSpec(type="rigid", cutoff_hz=50.0)
    both = replace(e, preset=e.preset.model_copy(update={"disturbance_observer": dob}))
    assert "together with disturbance_observer" in ss.not_modelled_reason(both)
    assert ss.predict_state_space(both, 10).why_not == ss.not_modelled_reason(both)


@pytest.mark.slow
def test_analyze_command_prints_the_state_space_loops(tmp_path) -> None:
    png = tmp_path / "lqr.png"
    for preset, extra in (("lqr-observer", ["--png", str(png)]), ("hinf-mixed", [])):
        out = subprocess.run([sys.executable, "-m", "runtime.cli", "analyze", preset, *extra],
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        assert "phase margin" in out.stdout and "flexible mode" in out.stdout and "clamps" in out.stdout
    assert png.stat().st_size > 20_000
