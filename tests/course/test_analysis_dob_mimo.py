"""The disturbance observer's and the two-motor controller's loop models (labs 9, 10:
runtime.design.analysis_dob, analysis_mimo) against their blocks, hand-derived cases and
python-control's own interconnections."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace

import io

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from runtime.blocks.dob import DisturbanceObserver
from runtime.blocks.filters import lowpass1_alpha
from runtime.blocks.mimo import ModalTwoMotor
from runtime.blocks.pid import Pid
from runtime.design import analysis_mimo, loopmodel, twoinput
from runtime.design.analysis import analyze
from runtime.design.analysis_dob import controller_with_dob, dob_ss, experiment_dob_ss
from runtime.design.analysis import predict_signals
from runtime.design.predicted import plant2_ss
from runtime.design.preview import preview
from runtime.headless import run_headless
from runtime.presets import load_preset

DT = 1e-3


def on_plant(experiment, **update):
    """The experiment on its rig with the plant changed (the DOB's nominal model follows the rig)."""
    plant = experiment.rig.plant.model_copy(update=update)
    return replace(experiment, rig=experiment.rig.model_copy(update={"plant": plant}))


def ideal(experiment, **update):
    """No current loop, no delay, no viscous friction: what the closed forms assume."""
    return on_plant(experiment, current_loop_lag_s=0.0, network_delay_s=0.0, motor_viscous_friction_nm_s_per_rad=0.0,
                    load_viscous_friction_nm_s_per_rad=0.0, **update)


def figure(analysis, key: str) -> float:
    return next(value for name, _words, value, _unit in analysis.kind_figures if name == key)


@pytest.mark.parametrize(("lag_s", "delay_s"), [(0.0012, 0.00075), (0.0, 0.0), (0.0005, 0.001)])
def test_the_dob_model_is_the_block(lag_s: float, delay_s: float) -> None:
    block = DisturbanceObserver(1.36e-3, 20.0, lag_s, delay_s, DT, 1e9)  # no clamp: the linear part
    block.reset(0.0)
    rng = np.random.default_rng(7)
    command, velocity = rng.normal(size=300), rng.normal(size=300)
    expected = [block.update(float(u), float(w)) for u, w in zip(command, velocity)]
    t = np.arange(300) * DT
    got = twoinput.forced(dob_ss(1.36e-3, 20.0, lag_s, delay_s, DT), t, np.vstack([command, velocity]))[0]
    assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_on_the_rigid_body_it_assumes_the_dob_sees_the_disturbance_one_period_late_through_q() -> None:
    """Hand-derived: a rigid body of the nominal inertia J, no lag, delay or friction, the
    torque of period k held over it: J (w[k] - w[k-1]) / dt = u[k-1] + d[k-1], so the DOB's
    raw estimate is d[k-1] exactly and d^ = q / (z - (1 - q)) d whatever the PI does. The
    torque step at the drive then acts as (1 - d^/d) = (z - 1) / (z - (1 - q)) of itself: the
    response with the DOB is the PI alone's through that high-pass. (The load inertia at its
    lowest allowed value makes the body rigid: the shaft's mode lies far above Nyquist.)"""
    exp = ideal(load_preset("dob-disturbance"), load_inertia_kg_m2=1e-7)
    alone = replace(exp, preset=exp.preset.model_copy(update={"disturbance_observer": None}))
    with_dob, pi_alone = analyze(exp, points=50), analyze(alone, points=50)
    q = lowpass1_alpha(exp.preset.disturbance_observer.cutoff_hz, DT)
    high_pass = control.ss(control.tf([1.0, -1.0], [1.0, -(1.0 - q)], DT))
    expected = twoinput.forced(high_pass, pi_alone.step_time_s, pi_alone.torque_step)[0]
    assert np.max(np.abs(pi_alone.torque_step)) > 20.0  # rad/s per N*m: a response worth comparing
    assert_allclose(with_dob.torque_step, expected, rtol=0, atol=1e-7)


def dob_interconnected(exp) -> control.StateSpace:
    """The DOB loop wired by named signals (python-control's interconnect), not by series."""
    dt, spec = exp.rig.period_s, loopmodel.loop_spec(exp.preset, exp.rig.period_s)
    plant = control.ss(loopmodel.plant_ss(exp.rig.plant, dt), inputs=["u"], outputs=["pm", "wm", "pl", "wl"])
    chain = control.ss(loopmodel.controller_ss(spec, dt), inputs=["pm", "wm", "pl", "wl"], outputs=["uc"])
    dob = control.ss(experiment_dob_ss(exp), inputs=["uc", "wm"], outputs=["v"])
    add = control.summing_junction(["v", "d"], "u", dt=dt)
    return control.interconnect([plant, chain, dob, add], inputs=["d"], outputs=["wm"])


def test_the_dob_loop_poles_and_margins_agree_with_python_control() -> None:
    exp = load_preset("dob-disturbance")
    a = analyze(exp)
    poles = np.linalg.eigvals(np.asarray(dob_interconnected(exp).A))
    assert_allclose(sorted(loopmodel.continuous_modes(poles, DT)), a.modes, rtol=1e-6)
    omega = np.geomspace(0.1, 0.999 * math.pi / DT, 40000)
    spec = loopmodel.loop_spec(exp.preset, DT)
    k = controller_with_dob(spec, experiment_dob_ss(exp), DT)
    loop = -twoinput.response(control.series(loopmodel.plant_ss(exp.rig.plant, DT), k), DT, omega)[0, 0]
    gm, pm, _sm, w_pc, w_gc, _w_sm = control.stability_margins(control.frd(loop, omega))
    assert a.phase_margin_deg == pytest.approx(pm, abs=0.2)
    assert a.gain_crossover_rad_s == pytest.approx(w_gc, rel=0.005)
    assert a.gain_margin_db == pytest.approx(20 * math.log10(gm), abs=0.1)
    assert a.phase_crossover_rad_s == pytest.approx(w_pc, rel=0.005)


def test_the_dob_cuts_the_load_step_peak_to_a_third_and_the_pi_alone_figure_is_the_baseline_loops() -> None:
    """Lab 9 before it runs: the preset's 0.05 N*m load step gives a peak motor velocity error
    of 0.30 rad/s with the DOB, 0.92 with the PI alone; the latter equals the peak of the
    covered PI loop's own prediction of the load step alone (runtime.design.predicted, another
    construction)."""
    exp = load_preset("dob-disturbance")
    a = analyze(exp)
    assert figure(a, "preset_load_step_peak_error_rad_s") == pytest.approx(0.300, abs=0.002)
    pi_alone = figure(a, "preset_load_step_peak_error_pi_alone_rad_s")
    assert pi_alone == pytest.approx(0.921, abs=0.002)
    baseline = load_preset("dob-disturbance", overrides=("disturbance_observer=null", "reference.value=0"))
    signals = predict_signals(baseline, 2500).signals  # the load step alone
    window = slice(1500, 2500)  # the lesson's window: 1.5 .. 2.5 s
    peak = np.max(np.abs(signals["reference.velocity_rad_s"][window] - signals["motor.velocity_rad_s"][window]))
    assert pi_alone == pytest.approx(peak, rel=1e-6)


def test_raising_q_cutoff_takes_damping_from_the_flexible_mode_until_the_loop_is_unstable() -> None:
    """The rigid nominal model does not know the shaft: 5, 10, 20 Hz keep the loop stable
    with less and less flexible-mode damping (the PI alone: 0.21), 40 Hz makes it unstable."""
    dampings = []
    for cutoff in (5.0, 10.0, 20.0):
        a = analyze(load_preset("dob-disturbance", overrides=(f"disturbance_observer.cutoff_hz={cutoff}",)), points=300)
        assert a.stable
        dampings.append(a.flexible_mode[1])
    assert dampings == sorted(dampings, reverse=True) and dampings[-1] < 0.5 * dampings[0]
    fast = analyze(load_preset("dob-disturbance", overrides=("disturbance_observer.cutoff_hz=40",)), points=300)
    assert not fast.stable and fast.flexible_mode[1] < 0.0
    assert "UNSTABLE" in predict_signals(load_preset("dob-disturbance", overrides=(
        "disturbance_observer.cutoff_hz=40",)), 100).why_not


@pytest.mark.slow
def test_the_cutoff_the_model_calls_unstable_trips_the_bench() -> None:
    """40 Hz on sim-paper: the flexible mode grows until an interlock stops the run, long
    before the load step; the summary's figures say the model predicted it unstable."""
    code, summary = run_headless("dob-disturbance", rig="sim-paper", overrides=("disturbance_observer.cutoff_hz=40",),
                                 as_fast_as_possible=True, out=io.StringIO(), baseline=False)
    assert code != 0 and summary["tripped"] and summary["trips"][0]["time_s"] < 1.5
    figure = summary["lesson_figures"]["disturbance_peak_error_rad_s"]
    assert figure["predicted"] is None and "UNSTABLE" in figure["why_no_prediction"]


ENCODER = ("controller.velocity_source.type=encoder", "measurement_filter.type=lowpass1",
           "measurement_filter.cutoff_hz=200.0", "controller.velocity.kd=0.0002")
VARIANTS = {  # every path of the models: the encoder difference, the measurement filter, D, the control filter
    "dob-disturbance": (*ENCODER, "controller.velocity_source.cutoff_hz=1000.0", "disturbance_observer.cutoff_hz=10",
                        "reference.value=5"),  # 10 rad/s would clamp the torque with D: not linear
    "mimo-two-motors": (*ENCODER, "controller.velocity_source.cutoff_hz=300.0", "control_filter.type=lowpass1",
                        "control_filter.cutoff_hz=300.0"),
}


@pytest.mark.slow
@pytest.mark.parametrize("preset", sorted(VARIANTS))
def test_measured_agrees_with_predicted_on_every_path_of_the_model(preset: str) -> None:
    """Labs 9 and 10 with the encoder's velocity, a measurement filter, D (and for MIMO a
    control-action filter) on sim-paper: every signal figure as predicted, to 1e-3, or to
    1e-8 rad/s absolute for the steady errors near 1e-6 (the encoder difference of positions
    up to 30 rad carries float rounding of about 1e-11 rad/s per cycle, which the integrators
    of the loop sum to about 1e-9)."""
    code, summary = run_headless(preset, rig="sim-paper", overrides=VARIANTS[preset], as_fast_as_possible=True,
                                 out=io.StringIO(), baseline=False)
    assert code == 0 and not summary["tripped"], summary["trips"]
    for name, got in summary["lesson_figures"].items():
        assert got["predicted"] is not None, (name, got.get("why_no_prediction"))
        assert got["measured"] == pytest.approx(got["predicted"], rel=1e-3, abs=1e-8), name


def test_the_mimo_model_is_the_block() -> None:
    """ModalTwoMotor driven by random velocities and a random reference: its two torques are
    the model's feedback part on (pm, wm, pl, wl) plus its reference path on r (linearity)."""
    exp = load_preset("mimo-two-motors", overrides=("controller.velocity.kd=0.0005",))
    spec = loopmodel.loop_spec(exp.preset, DT)
    v = exp.preset.controller.velocity
    plant = exp.rig.plant
    block = ModalTwoMotor(Pid(v.kp, v.ki, v.kd, DT, v.derivative_filter_s, 1e9), plant.motor_inertia_kg_m2,
                          plant.total_load_inertia_kg_m2, exp.preset.mimo.twist_damping_nm_s_per_rad, 1e9)
    rng = np.random.default_rng(3)
    n = 300
    reference, wm, wl = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
    wm[0] = wl[0] = 0.0  # from rest: the Pid takes no derivative at its first sample, the model's history is 0
    expected = []
    for r, m, load in zip(reference, wm, wl):
        block.load_velocity = float(load)
        expected.append((block.update(float(r), float(m)), block.load_torque_nm))
    t = np.arange(n) * DT
    y = np.vstack([np.zeros(n), wm, np.zeros(n), wl])
    got = (twoinput.forced(analysis_mimo.mimo_controller_ss(exp, spec, DT), t, y)
           + twoinput.forced(analysis_mimo.reference_path(exp, spec, DT), t, reference))
    assert_allclose(got.T, expected, rtol=1e-10, atol=1e-10)


def test_the_twist_damper_gives_the_closed_form_damping_without_delay_or_lag() -> None:
    """Hand-derived (runtime/blocks/mimo.py): the shares Im/J, Il/J do not twist the shaft,
    so the twist obeys th'' = -(c + b)(1/Im + 1/Il) th' - k (1/Im + 1/Il) th, and the rigid
    body J w' = PI: w_n^2 = ki/J, damping kp / (2 sqrt(ki J)). The discrete poles approach
    both as the period shrinks: at 10 us within 0.2 %."""
    dt = 1e-5
    exp = ideal(load_preset("mimo-two-motors"))
    exp = replace(exp, rig=exp.rig.model_copy(update={"period_s": dt}))
    plant = exp.rig.plant
    spec = loopmodel.loop_spec(exp.preset, dt)
    poles = twoinput.poles(plant2_ss(plant, dt), analysis_mimo.mimo_controller_ss(exp, spec, dt))
    rigid, twist = loopmodel.continuous_modes(poles, dt)
    flexibility = 1 / plant.motor_inertia_kg_m2 + 1 / plant.load_inertia_kg_m2
    wn = math.sqrt(plant.shaft_stiffness_nm_per_rad * flexibility)
    c = exp.preset.mimo.twist_damping_nm_s_per_rad + plant.shaft_damping_nm_s_per_rad
    assert twist == pytest.approx((wn, c * flexibility / (2 * wn)), rel=2e-3)
    assert analysis_mimo.twist_damping_closed_form(exp, plant) == pytest.approx((wn, c * flexibility / (2 * wn)))
    inertia = plant.motor_inertia_kg_m2 + plant.load_inertia_kg_m2
    assert rigid == pytest.approx((math.sqrt(spec.ki / inertia), spec.kp / (2 * math.sqrt(spec.ki * inertia))), rel=2e-3)


def test_each_input_loop_with_the_other_closed_agrees_with_python_control() -> None:
    """Each loop broken at its own input, the other closed by python-control's feedback."""
    exp = load_preset("mimo-two-motors")
    a = analyze(exp)
    spec = loopmodel.loop_spec(exp.preset, DT)
    p, k = plant2_ss(exp.rig.plant, DT), analysis_mimo.mimo_controller_ss(exp, spec, DT)
    omega = np.geomspace(0.1, 0.999 * math.pi / DT, 40000)
    got = {"motor": (a.phase_margin_deg, a.gain_crossover_rad_s, a.gain_margin_db, a.phase_crossover_rad_s),
           "load": tuple(figure(a, f"load_input_{key}") for key in
                         ("phase_margin_deg", "gain_crossover_rad_s", "gain_margin_db", "phase_crossover_rad_s"))}
    for side, (this, other) in {"motor": (0, 1), "load": (1, 0)}.items():
        closed_other = control.feedback(p, _row_only(k, other), sign=+1)  # the other input's loop closed
        loop = -twoinput.response(control.series(closed_other[:, this], k[this, :]), DT, omega)[0, 0]
        gm, pm, _sm, w_pc, w_gc, _w_sm = control.stability_margins(control.frd(loop, omega))
        assert got[side][0] == pytest.approx(pm, abs=0.2), side
        assert got[side][1] == pytest.approx(w_gc, rel=0.005), side
        assert got[side][2] == pytest.approx(20 * math.log10(gm), abs=0.1), side
        assert got[side][3] == pytest.approx(w_pc, rel=0.005), side


def _row_only(k: control.StateSpace, row: int) -> control.StateSpace:
    """The controller with only output `row` kept (the other command zero)."""
    keep = np.zeros((2, 2))
    keep[row, row] = 1.0
    return control.series(k, twoinput.gain_ss(keep, k.dt))


def test_the_singular_value_peak_is_that_of_python_controls_input_sensitivity() -> None:
    exp = load_preset("mimo-two-motors")
    a = analyze(exp)
    spec = loopmodel.loop_spec(exp.preset, DT)
    p, k = plant2_ss(exp.rig.plant, DT), analysis_mimo.mimo_controller_ss(exp, spec, DT)
    sensitivity = control.feedback(twoinput.gain_ss(np.eye(2), DT), control.series(p, k), sign=+1)  # (I - K P)^-1
    s = twoinput.response(sensitivity, DT, a.omega_rad_s)
    sigma = np.linalg.svd(np.moveaxis(s, 2, 0), compute_uv=False)[:, 0]
    assert figure(a, "sensitivity_sigma_peak") == pytest.approx(float(np.max(sigma)), rel=1e-9)
    assert figure(a, "sensitivity_sigma_peak") >= a.sensitivity_peak  # no single loop's Ms exceeds it


def test_a_twist_damper_past_what_the_delay_allows_is_predicted_unstable() -> None:
    low, high = (analyze(load_preset("mimo-two-motors", overrides=(f"mimo.twist_damping_nm_s_per_rad={c}",)),
                         points=300) for c in (0.05, 0.2))
    assert low.stable and low.flexible_mode[1] > 0.2
    assert not high.stable


@pytest.mark.parametrize("preset", ["dob-disturbance", "mimo-two-motors"])
def test_the_tune_preview_gives_the_numbers(preset: str) -> None:
    exp = load_preset(preset)
    current = {"controller.velocity.kp": 0.04, "controller.velocity.ki": 0.3}
    got = preview(exp, current, "controller.velocity.kp", 0.06)
    for side in ("current", "proposed"):
        figures = got[side]
        assert figures["covered"] and figures["stable"], figures
        assert math.isfinite(figures["phase_margin_deg"]) and figures["sensitivity_peak"] > 1.0
        assert 0.0 < figures["flexible_mode"]["damping"] < 1.0
    assert got["proposed"]["sensitivity_peak"] != got["current"]["sensitivity_peak"]
    assert not got["unstable"]


def test_analyze_command_prints_both() -> None:
    for preset, words in (("dob-disturbance", "with the PI alone"), ("mimo-two-motors", "second motor's input")):
        out = subprocess.run([sys.executable, "-m", "runtime.cli", "analyze", preset], capture_output=True, text=True,
                             timeout=300)
        assert out.returncode == 0, out.stderr
        assert "phase margin" in out.stdout and "flexible mode" in out.stdout and words in out.stdout


def test_the_dob_beside_the_two_motor_controller_is_refused_not_guessed() -> None:
    exp = load_preset("mimo-two-motors", overrides=("disturbance_observer.type=rigid", "disturbance_observer.cutoff_hz=20"))
    a = analyze(exp)
    assert not a.covered and a.phase_margin_deg is None
    assert "MIMO controller alone, not together with disturbance_observer" in a.note
    assert predict_signals(exp, 10).why_not == a.note
