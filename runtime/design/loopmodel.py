"""The linear discrete model of a preset's closed loop, for designs done at build time and
for the model-based lesson metrics (closed-loop damping, largest stable gain).

Plant: the simulator's own exact discretisation (runtime.design.discretisation.discretise:
ZOH, fractional network delay, current-loop lag), motor torque command -> outputs
(motor position, motor velocity, load position, load velocity). Controller: the velocity
PI(D) of runtime.blocks.pid with its feedback and torque filters, the velocity source
(drive or encoder difference), an optional position P loop and an optional
control-action filter, each written as the discrete transfer function its block realises.
Everything is a python-control state-space system with dt = the loop period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import control
import numpy as np

from runtime.design.discretisation import discretise
from runtime.blocks.filters import LowPass1, LowPass2, lowpass1_alpha, _tustin_coefficients
from runtime.blocks.biquad import Biquad
from runtime.config.schema import PlantParams
from runtime.design.models import design_plant
from runtime.design.preset_blocks import make_course_filter, make_filter

OUTPUTS = ("pm", "wm", "pl", "wl")


def plant_ss(plant: PlantParams, dt_s: float) -> control.StateSpace:
    """Motor torque command -> (pm, wm, pl, wl), exact at the samples (memoised: gain
    sweeps rebuild the loop many times around the same plant)."""
    return _plant_ss(plant.model_dump_json(), dt_s)


@lru_cache(maxsize=32)
def _plant_ss(plant_json: str, dt_s: float) -> control.StateSpace:
    plant = PlantParams.model_validate_json(plant_json)
    model = discretise(plant, dt_s)
    n = len(model.states)
    idx = {name: model.states.index(name) for name in OUTPUTS}
    a = np.zeros((n + 1, n + 1))
    a[:n, :n] = model.phi
    a[:n, n] = model.gamma_old[:, 0]  # the previous command, held for the delay's fraction
    b = np.zeros((n + 1, 1))
    b[:n, 0] = model.gamma_new[:, 0]
    b[n, 0] = 1.0
    c = np.zeros((4, n + 1))
    for row, name in enumerate(OUTPUTS):
        c[row, idx[name]] = 1.0
    sys = control.ss(a, b, c, np.zeros((4, 1)), dt_s)
    for _ in range(model.whole_delay_periods):  # whole periods of delay: z^-1 each
        sys = control.series(control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], dt_s), sys)
    return sys


def filter_tf(block: object, dt_s: float) -> control.TransferFunction:
    """The discrete transfer function a filter block realises (None or Passthrough: 1)."""
    if isinstance(block, LowPass1):
        a = lowpass1_alpha(block.cutoff_hz, dt_s)
        return control.tf([a, 0.0], [1.0, -(1.0 - a)], dt_s)
    if isinstance(block, LowPass2):
        b0, a1, a2 = _tustin_coefficients(block.cutoff_hz, block.damping, dt_s)
        return control.tf([b0, 2 * b0, b0], [1.0, a1, a2], dt_s)
    if isinstance(block, Biquad):
        return control.tf([block.b0, block.b1, block.b2], [1.0, block.a1, block.a2], dt_s)
    return control.tf([1.0], [1.0], dt_s)


@dataclass(frozen=True)
class LoopSpec:
    """The controller of a velocity or cascade loop, in numbers."""

    kp: float  # N*m*s/rad
    ki: float  # N*m/rad
    kd: float = 0.0  # N*m*s^2/rad
    derivative_filter_s: float = 0.0005
    position_kp: float = 0.0  # 1/s, 0: no position loop
    feedback_side: str = "motor"  # which velocity is fed back: "motor" or "load"
    encoder_cutoff_hz: float | None = None  # None: the drive's velocity
    feedback_filter: object = None
    torque_filter: object = None
    control_filter: object = None
    measurement_filter: object = None


def controller_ss(spec: LoopSpec, dt_s: float) -> control.StateSpace:
    """(pm, wm, pl, wl) -> torque command, the negative of the feedback path (reference 0)."""
    z = control.tf([1.0, 0.0], [1.0], dt_s)
    pi = spec.kp + spec.ki * dt_s * z / (z - 1.0)
    alpha = -math.expm1(-dt_s / spec.derivative_filter_s)
    d = spec.kd * alpha * (z - 1.0) / (dt_s * (z - (1.0 - alpha)))
    series = filter_tf(spec.torque_filter, dt_s) * filter_tf(spec.control_filter, dt_s)
    velocity_path = -series * (pi + d) * filter_tf(spec.feedback_filter, dt_s) * filter_tf(spec.measurement_filter, dt_s)
    p_index, w_index = (0, 1) if spec.feedback_side == "motor" else (2, 3)
    paths = {}
    if spec.encoder_cutoff_hz is not None:
        a = lowpass1_alpha(spec.encoder_cutoff_hz, dt_s)
        paths[p_index] = velocity_path * (a * (z - 1.0) / (dt_s * (z - (1.0 - a))))
    else:
        paths[w_index] = velocity_path
    if spec.position_kp > 0.0:
        position_path = -series * pi * spec.position_kp
        paths[0] = position_path + paths[0] if 0 in paths else position_path
    return _row(paths, dt_s)


def _row(paths: dict[int, control.TransferFunction], dt_s: float) -> control.StateSpace:
    """A 4-input, 1-output state-space system summing SISO paths (no shared states)."""
    blocks = [control.ss(control.minreal(paths[i], verbose=False)) for i in sorted(paths)]
    sys = control.append(*blocks) if len(blocks) > 1 else blocks[0]
    a, b, c, d = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (sys.A, sys.B, sys.C, sys.D))
    b_full = np.zeros((a.shape[0], 4))
    d_full = np.zeros((1, 4))
    for column, i in enumerate(sorted(paths)):
        b_full[:, i] = b[:, column] if b.size else 0.0
        d_full[0, i] = d[column, column]
    return control.ss(a, b_full, c.sum(axis=0, keepdims=True), d_full, dt_s)


def closed_loop_poles(plant: PlantParams, spec: LoopSpec, dt_s: float) -> np.ndarray:
    """Discrete poles of the loop closed by the controller (positive feedback of its
    negative path)."""
    p, k = plant_ss(plant, dt_s), controller_ss(spec, dt_s)
    closed = control.feedback(p, k, sign=+1)
    return np.linalg.eigvals(np.asarray(closed.A))


def continuous_modes(poles_z: np.ndarray, dt_s: float) -> list[tuple[float, float]]:
    """(natural frequency [rad/s], damping) of every pole pair with positive imaginary part."""
    modes = []
    for zp in poles_z:
        if abs(zp) < 1e-12 or zp.imag <= 1e-9:
            continue
        s = np.log(zp) / dt_s
        wn = abs(s)
        modes.append((float(wn), float(-s.real / wn)))
    return sorted(modes)


def is_stable(poles_z: np.ndarray) -> bool:
    """All poles inside the unit circle, except the rigid positions' integrators (z = 1
    exactly) that a velocity loop leaves alone."""
    moving = poles_z[np.abs(poles_z - 1.0) > 1e-9]
    return bool(np.all(np.abs(moving) < 1.0 - 1e-9))


def flexible_mode(plant: PlantParams, spec: LoopSpec, dt_s: float, band_rad_s: tuple[float, float] = (40.0, 1500.0),
                  near_rad_s: float | None = None) -> tuple[float, float]:
    """The least damped oscillatory closed-loop mode in `band_rad_s` (or the one nearest
    `near_rad_s`): (w [rad/s], damping)."""
    modes = [m for m in continuous_modes(closed_loop_poles(plant, spec, dt_s), dt_s) if band_rad_s[0] <= m[0] <= band_rad_s[1]]
    if not modes:
        raise ValueError("the closed loop has no oscillatory mode in the band")
    if near_rad_s is not None:
        return min(modes, key=lambda m: abs(m[0] - near_rad_s))
    return min(modes, key=lambda m: m[1])


def largest_stable_gain(plant: PlantParams, spec: LoopSpec, dt_s: float, kp_max: float = 10.0) -> float:
    """The largest velocity kp [N*m*s/rad] (ki/kp kept) that leaves the loop stable, by
    bisection on the closed-loop poles; the loop must be stable at a tiny kp."""
    ratio = spec.ki / spec.kp if spec.kp > 0 else 0.0

    def stable(kp: float) -> bool:
        trial = LoopSpec(**{**spec.__dict__, "kp": kp, "ki": ratio * kp})
        return is_stable(closed_loop_poles(plant, trial, dt_s))

    low, high = kp_max * 1e-4, kp_max
    if stable(high):
        return high
    for _ in range(40):
        mid = math.sqrt(low * high)
        low, high = (mid, high) if stable(mid) else (low, mid)
    return low


def best_damping(plant: PlantParams, spec: LoopSpec, dt_s: float, kp_max: float, points: int = 60) -> tuple[float, float]:
    """(kp, damping): the velocity gain (ki/kp kept) in (0, kp_max] that damps the least
    damped flexible mode most, on a log grid."""
    ratio = spec.ki / spec.kp if spec.kp > 0 else 0.0
    best = (0.0, -math.inf)
    for kp in np.geomspace(kp_max / 1000.0, kp_max, points):
        trial = LoopSpec(**{**spec.__dict__, "kp": float(kp), "ki": ratio * float(kp)})
        poles = closed_loop_poles(plant, trial, dt_s)
        if not is_stable(poles):
            continue
        try:
            damping = flexible_mode(plant, trial, dt_s)[1]
        except ValueError:
            continue
        if damping > best[1]:
            best = (float(kp), damping)
    return best


def loop_spec(preset: object, dt_s: float) -> LoopSpec:
    """The LoopSpec of a validated preset's controller and its course filters."""
    c = preset.controller
    v = c.velocity
    source = c.velocity_source
    return LoopSpec(
        kp=v.kp, ki=v.ki, kd=v.kd, derivative_filter_s=v.derivative_filter_s,
        position_kp=c.position.kp if c.type == "cascade" else 0.0,
        feedback_side=getattr(c, "feedback_side", "motor"),
        encoder_cutoff_hz=source.cutoff_hz if source.type == "encoder" else None,
        feedback_filter=make_filter(c.feedback_filter, dt_s),
        torque_filter=make_filter(c.torque_filter, dt_s),
        control_filter=make_course_filter(preset.control_filter, dt_s),
        measurement_filter=make_course_filter(preset.measurement_filter, dt_s),
    )


def _velocity_path(spec: LoopSpec, dt_s: float) -> control.TransferFunction:
    """The velocity PI with the torque and control-action filters after it."""
    z = control.tf([1.0, 0.0], [1.0], dt_s)
    pi = spec.kp + spec.ki * dt_s * z / (z - 1.0)
    return filter_tf(spec.torque_filter, dt_s) * filter_tf(spec.control_filter, dt_s) * pi


def _closed_loop(plant: PlantParams, spec: LoopSpec, dt_s: float, omega_rad_s: np.ndarray, output: int,
                 path: control.TransferFunction | None = None) -> np.ndarray:
    """P_out * path / (1 - K P) at each frequency: output `output` (0 pm, 1 wm, 2 pl, 3 wl)
    of the closed loop to a signal entering the torque command through `path` (none: 1).
    Evaluated next to z = 1, which is the positions' pole."""
    p, k = plant_ss(plant, dt_s), controller_ss(spec, dt_s)
    out = []
    for w in omega_rad_s:
        zk = np.exp(1j * max(float(w), 1e-3) * dt_s)
        pz = np.asarray(p(zk)).reshape(4)
        kz = np.asarray(k(zk)).reshape(4)
        gain = complex(np.asarray(path(zk)).squeeze()) if path is not None else 1.0
        out.append(pz[output] * gain / (1.0 - kz @ pz))
    return np.array(out)


def reference_response(plant: PlantParams, spec: LoopSpec, dt_s: float, omega_rad_s: np.ndarray) -> np.ndarray:
    """T(e^{jw dt}): motor position response to the position reference of a cascade,
    T = -P_pm K_r / (1 - K P), K_r the reference's path (the position P loop)."""
    if spec.position_kp <= 0.0:
        raise ValueError("the reference response needs a position loop (controller type cascade)")
    reference_path = -_velocity_path(spec, dt_s) * spec.position_kp  # acts on (pm - r): on r with the opposite sign
    return -_closed_loop(plant, spec, dt_s, omega_rad_s, 0, reference_path)


def velocity_reference_response(plant: PlantParams, spec: LoopSpec, dt_s: float, omega_rad_s: np.ndarray,
                                output: int = 3) -> np.ndarray:
    """Response of output (0 pm, 1 wm, 2 pl, 3 wl) to the velocity reference of a velocity
    loop: u = series * PI * r + K y, so y/r = P_out series PI / (1 - K P)."""
    return _closed_loop(plant, spec, dt_s, omega_rad_s, output, _velocity_path(spec, dt_s))


def bandwidth_rad_s(response: np.ndarray, omega_rad_s: np.ndarray) -> float:
    """First frequency where |response| falls below 1/sqrt(2) of its low-frequency value."""
    below = np.nonzero(np.abs(response) < np.abs(response[0]) / math.sqrt(2.0))[0]
    return float(omega_rad_s[below[0]]) if len(below) else math.nan


def min_damping(plant: PlantParams, spec: LoopSpec, dt_s: float) -> float:
    """Smallest damping of the oscillatory closed-loop modes above 20 rad/s (-inf if unstable)."""
    poles = closed_loop_poles(plant, spec, dt_s)
    if not is_stable(poles):
        return -math.inf
    modes = [m for m in continuous_modes(poles, dt_s) if 20.0 < m[0] < math.pi / dt_s]
    return min((m[1] for m in modes), default=1.0)


def correction_system(plant: PlantParams, loop: LoopSpec, dt: float) -> control.StateSpace:
    """From the ILC's correction on the position reference to (pm, wm, pl, wl): through the
    position gain and the velocity PI with its filters, the loop closed."""
    closed = control.feedback(plant_ss(plant, dt), controller_ss(loop, dt), sign=+1)
    path = _velocity_path(loop, dt) * loop.position_kp  # the cascade's reference path
    return control.series(control.ss(control.minreal(path, verbose=False)), closed)


def torque_to_velocity_response(plant: PlantParams, spec: LoopSpec, dt_s: float, omega_rad_s: np.ndarray) -> np.ndarray:
    """Motor velocity response to a torque added to the loop's command, loop closed:
    P_wm / (1 - K P)."""
    return _closed_loop(plant, spec, dt_s, omega_rad_s, 1)


def harmonic_responses(experiment: object, w0_rad_s: float) -> np.ndarray:
    """The loop model's torque-to-velocity response at each harmonic order of the preset's
    repetitive section (the harmonic canceller inverts it)."""
    spec, rig = experiment.preset.repetitive, experiment.rig
    plant = design_plant(spec.model, rig, experiment.preset_path)
    return torque_to_velocity_response(plant, loop_spec(experiment.preset, rig.period_s), rig.period_s,
                                       np.array(spec.orders) * w0_rad_s)
