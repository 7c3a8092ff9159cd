"""The preset's `robust` section: the H-infinity / H2 design of runtime.design.robust on the
preset's design plant, run in the place of the velocity loop, and its lesson numbers."""

from __future__ import annotations

import math

import numpy as np

from runtime.design.robust import (RobustDesign, RobustWeights, StateSpaceController, discrete_closed_loop_poles,
                                   synthesise)
from runtime.config.load import Experiment
from runtime.design.models import design_plant
from runtime.errors import CommandRefused


def design_robust(experiment: Experiment) -> RobustDesign:
    """The preset's synthesis (build time: python-control and slycot)."""
    spec, rig = experiment.preset.robust, experiment.rig
    plant = design_plant(spec.model, rig, experiment.preset_path)
    weights = RobustWeights(spec.bandwidth_rad_s, spec.peak_sensitivity, spec.low_frequency_error,
                            spec.control_gain_max, spec.control_rolloff_rad_s, spec.load_torque_nm, spec.q_twist)
    return synthesise(plant, rig.period_s, weights, spec.type)


class RobustLoop:
    """The synthesised controller in the place of the velocity loop: update(velocity_ref,
    velocity) like a VelocityLoop; p_term is its feedthrough part D e, i_term its state
    part C x, d_term 0, for the recording."""

    __slots__ = ("block", "p_term", "i_term", "d_term", "pid")

    def __init__(self, experiment: Experiment, torque_limit_nm: float) -> None:
        # only the matrices are kept: the chain is built in the server and pickled to the
        # loop process, and python-control's systems do not pickle
        self.block = StateSpaceController.from_design(design_robust(experiment), torque_limit_nm)
        self.p_term = self.i_term = self.d_term = 0.0
        self.pid = self

    def update(self, velocity_ref: float, velocity_meas: float) -> float:
        u = self.block.update(velocity_ref - velocity_meas)
        self.i_term = self.block.state_term
        self.p_term = u - self.i_term
        return u

    def reset(self, value: float = 0.0) -> None:
        self.block.reset()

    def set_gain(self, name: str, value: float) -> None:
        raise CommandRefused(f"the robust controller has no live {name}: it comes from the synthesis")


def robust_metric(kind: str, experiment: Experiment) -> float:
    """robust_norm: the achieved norm of the synthesis; robust_sensitivity_peak: max |S| of
    the discrete controller on the rig's exact discrete plant (its model may differ); robust_min_damping: the smallest damping of
    its closed-loop poles (NaN when unstable). NaN without a robust section (the baseline
    run of --set robust=null)."""
    if experiment.preset.robust is None:
        return math.nan
    design = design_robust(experiment)
    if kind == "robust_norm":
        return design.norm
    plant = experiment.rig.plant  # the rig's own plant, not the design model: the checks judge the design on it
    if kind == "robust_sensitivity_peak":
        return sensitivity_peak(plant, design)
    poles = discrete_closed_loop_poles(plant, design)
    if np.max(np.abs(poles)) >= 1.0:
        return math.nan
    s = np.log(poles.astype(complex)) / design.dt_s
    return float(min((-p.real / abs(p) for p in s if p.imag > 1e-9), default=1.0))


def sensitivity_peak(plant, design: RobustDesign, points: int = 4000) -> float:
    """max |1 / (1 + G K)| over (0, Nyquist] of the discrete loop on the exact plant."""
    from runtime.design.loopmodel import plant_ss  # python-control: build time only

    dt = design.dt_s
    loop = plant_ss(plant, dt)[1, 0] * design.discrete
    omega = np.logspace(-2, math.log10(math.pi / dt), points)
    response = np.asarray(loop(np.exp(1j * omega * dt))).ravel()
    return float(np.max(np.abs(1.0 / (1.0 + response))))
