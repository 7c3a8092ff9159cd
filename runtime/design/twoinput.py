"""Loops whose controller is one state-space system from the plant's outputs (pm, wm, pl,
wl) to its torque commands: what the disturbance observer's and the two-motor controller's
analyses share (runtime.design.analysis_dob, runtime.design.analysis_mimo).

The plant is runtime.design.predicted.plant2_ss (both torque commands, the simulator's exact
discretisation); a controller with one output (the motor's) is padded with a zero row for
the load's. Every system has dt = the loop period; the sign convention is loopmodel's:
the controller's outputs are ADDED to the plant's inputs (u = K y + external), so a
negative-feedback loop gain is L = -K P.
"""

from __future__ import annotations

import math

import control
import numpy as np

from runtime.config.load import Experiment
from runtime.design.analysis_result import LoopAnalysis, margins
from runtime.design import loopmodel

ALONE = ("disturbance_observer", "mimo", "state_feedback", "robust", "repetitive", "ilc")
"""Sections that put a controller of their own in the loop: the models here hold one of the
first two at a time, and none of the others beside it."""


def combination_reason(experiment: Experiment, section: str | tuple[str, ...], words: str) -> str | None:
    """Why the model of `section` (or of any of a tuple of sections, one of which the preset
    has) does not hold this preset (another controller beside it), or None."""
    preset = experiment.preset
    own = (section,) if isinstance(section, str) else section
    others = [name for name in ALONE if name not in own and getattr(preset, name, None) is not None]
    if others:
        return (f"{preset.name}: the loop model holds {words} alone, not together with {others[0]}; "
                f"nothing is predicted")
    if preset.kind != "velocity":
        return f"{preset.name}: {words} runs on kind velocity (this preset is kind {preset.kind}); nothing is predicted"
    return None


def z_tf(dt_s: float) -> control.TransferFunction:
    return control.tf([1.0, 0.0], [1.0], dt_s)


def gain_ss(gain: np.ndarray | list, dt_s: float) -> control.StateSpace:
    """A static gain matrix as a system without states."""
    gain = np.atleast_2d(np.asarray(gain, dtype=float))
    rows, cols = gain.shape
    return control.ss(np.zeros((0, 0)), np.zeros((0, cols)), np.zeros((rows, 0)), gain, dt_s)


def stack(*systems: control.StateSpace) -> control.StateSpace:
    """The systems side by side on the same inputs, their outputs one below the other."""
    dt = systems[0].dt
    mats = [tuple(np.atleast_2d(np.asarray(m, dtype=float)) for m in (s.A, s.B, s.C, s.D)) for s in systems]
    inputs = mats[0][3].shape[1]
    sizes = [a.shape[0] if a.size else 0 for a, _, _, _ in mats]
    n = sum(sizes)
    a_all, b_all = np.zeros((n, n)), np.zeros((n, inputs))
    c_all = np.zeros((sum(d.shape[0] for *_, d in mats), n))
    row = col = 0
    for (a, b, c, d), size in zip(mats, sizes):
        a_all[col:col + size, col:col + size] = a.reshape(size, size)
        b_all[col:col + size] = b.reshape(size, inputs)
        c_all[row:row + d.shape[0], col:col + size] = c.reshape(d.shape[0], size)
        row, col = row + d.shape[0], col + size
    return control.ss(a_all, b_all, c_all, np.vstack([d for *_, d in mats]), dt)


def pad_load_row(k: control.StateSpace) -> control.StateSpace:
    """A motor-only controller (4 -> 1) as a two-command one (4 -> 2), the load's command 0."""
    return control.ss(k.A, k.B, np.vstack([k.C, np.zeros_like(k.C)]), np.vstack([k.D, np.zeros_like(k.D)]), k.dt)


def velocity_path(spec: loopmodel.LoopSpec, dt_s: float, side: str) -> control.StateSpace:
    """(pm, wm, pl, wl) -> the velocity the chain measures on `side` ("motor" or "load"):
    the drive's, or the encoder difference's (runtime.blocks.estimators) when the preset's
    velocity source is the encoder."""
    p_index, w_index = (0, 1) if side == "motor" else (2, 3)
    if spec.encoder_cutoff_hz is None:
        return loopmodel._row({w_index: control.tf([1.0], [1.0], dt_s)}, dt_s)  # noqa: SLF001 - the same rows
    z, a = z_tf(dt_s), loopmodel.lowpass1_alpha(spec.encoder_cutoff_hz, dt_s)
    return loopmodel._row({p_index: a * (z - 1.0) / (dt_s * (z - (1.0 - a)))}, dt_s)  # noqa: SLF001


def poles(plant_sys: control.StateSpace, controller: control.StateSpace) -> np.ndarray:
    """Discrete poles of the plant with the controller's outputs added to its inputs."""
    return np.linalg.eigvals(np.asarray(control.feedback(plant_sys, controller, sign=+1).A))


def unstable_reason(experiment: Experiment, closed: control.StateSpace) -> str | None:
    """Why nothing is predicted when the closed loop is unstable: its linear signals grow
    without bound (the bench trips), so no figure of them means anything."""
    if loopmodel.is_stable(np.linalg.eigvals(np.asarray(closed.A))):
        return None
    return (f"{experiment.preset.name}: the loop model predicts an UNSTABLE loop (motionbench analyze "
            f"{experiment.preset.name} shows it); its signals diverge, nothing is predicted")


def response(system: control.StateSpace, dt_s: float, omega_rad_s: np.ndarray) -> np.ndarray:
    """The frequency response as (outputs, inputs, frequencies)."""
    value = np.asarray(system(np.exp(1j * omega_rad_s * dt_s)))
    return value.reshape(system.noutputs, system.ninputs, len(omega_rad_s))


def forced(system: control.StateSpace, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Outputs (rows) of `system` from rest, driven by the rows of u sampled at t."""
    return np.asarray(control.forced_response(system, T=t, U=np.atleast_2d(u), squeeze=False).outputs)


def loop_figures(name: str, note: str, omega: np.ndarray, loop: np.ndarray, evaluate, closed_poles: np.ndarray,
                 dt_s: float, reference: np.ndarray, output: str, steps: tuple[np.ndarray, np.ndarray, np.ndarray],
                 kind_figures: tuple = ()) -> LoopAnalysis:
    """The LoopAnalysis of a loop broken at one input: L on the grid (and `evaluate`: omega ->
    L, to refine the crossings), the closed loop's poles, the controlled output's reference
    response on the grid, and (t, reference step, torque step) of that output."""
    gm, w_pc, pm, w_gc = margins(loop, omega, evaluate)
    sensitivity = np.abs(1.0 / (1.0 + loop))
    peak = int(np.argmax(sensitivity))
    modes = tuple(loopmodel.continuous_modes(closed_poles, dt_s))
    flexible = [m for m in modes if 40.0 <= m[0] <= 1500.0]
    bandwidth = loopmodel.bandwidth_rad_s(reference, omega)
    t, step, torque_step = steps
    return LoopAnalysis(
        name, covered=True, note=note, stable=loopmodel.is_stable(closed_poles), gain_margin_db=gm,
        phase_crossover_rad_s=w_pc, phase_margin_deg=pm, gain_crossover_rad_s=w_gc,
        sensitivity_peak=float(sensitivity[peak]), sensitivity_peak_rad_s=float(omega[peak]), modes=modes,
        flexible_mode=min(flexible, key=lambda m: m[1]) if flexible else None,
        bandwidth_rad_s=bandwidth if math.isfinite(bandwidth) else None, output=output,
        step_time_s=t, step=step, torque_step=torque_step, omega_rad_s=omega, loop_gain=loop,
        kind_figures=tuple(kind_figures))


def step_time(dt_s: float, duration_s: float) -> np.ndarray:
    return np.arange(int(round(duration_s / dt_s)) + 1) * dt_s


def peak_abs(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if len(x) else math.nan
