"""The lesson numbers of a preset's `robust` section: the H-infinity / H2 design of
runtime.design.robust judged on the rig's exact plant (the controller runs in the chain as
runtime.stages.RobustLoop)."""

from __future__ import annotations

import math

import numpy as np

from runtime.config.load import Experiment
from runtime.design.robust import RobustDesign, design_robust, discrete_closed_loop_poles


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
