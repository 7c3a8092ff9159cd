"""The lesson numbers of a preset's `robust` section: the H-infinity / H2 design of
runtime.design.robust judged on the rig's exact plant, in the loop the chain runs
(runtime.stages.RobustLoop: the preset's velocity source and filters around the controller,
as runtime.design.analysis_statespace writes it)."""

from __future__ import annotations

import math

import numpy as np

from runtime.config.load import Experiment
from runtime.design.robust import design_robust


def robust_metric(kind: str, experiment: Experiment) -> float:
    """robust_norm: the synthesis' norm (gamma, or the H2 norm) on its own continuous design
    problem; robust_sensitivity_peak: max |S| of the loop at the plant input on the rig's
    exact discrete plant (the design's model may differ); robust_min_damping: the smallest
    damping of that loop's oscillatory poles (NaN when unstable). NaN without a robust
    section (the baseline run of --set robust=null)."""
    if experiment.preset.robust is None:
        return math.nan
    if kind == "robust_norm":
        return design_robust(experiment).norm
    from runtime.design import analysis_statespace, loopmodel  # python-control: build time only
    from runtime.design.predicted import plant2_ss

    plant, dt = experiment.rig.plant, experiment.rig.period_s  # the rig's own plant: the checks judge the design on it
    law = analysis_statespace.controller(experiment)
    if kind == "robust_sensitivity_peak":
        omega = np.logspace(-2, math.log10(math.pi / dt), 4000)
        return float(np.max(np.abs(1.0 / (1.0 + analysis_statespace.loop_gain(plant, law, dt, omega)))))
    closed = analysis_statespace.closed_loop(plant2_ss(plant, dt), law)
    poles = np.linalg.eigvals(np.asarray(closed.A))
    if not loopmodel.is_stable(poles):
        return math.nan
    return min((z for _, z in loopmodel.continuous_modes(poles, dt)), default=1.0)
