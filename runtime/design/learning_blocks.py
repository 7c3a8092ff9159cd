"""The learning controllers' blocks built from a validated preset (repetitive control,
ILC): the chain's (runtime.stages) and the loop model's (runtime.design.analysis_learning,
predicted_learning) alike, so that the analysis and the prediction use the very learner the
run uses, designed on its own model; and `without_learning`, the experiment's feedback loop
that the learning acts through, which both models analyse first."""

from __future__ import annotations

import math
from dataclasses import replace

from runtime.blocks.ilc import IterativeLearning, LiftedLearning
from runtime.blocks.repetitive import HarmonicCanceller, RepetitiveController
from runtime.config.load import Experiment


def without_learning(experiment: Experiment) -> Experiment:
    """The experiment's feedback loop alone (the learning section removed)."""
    return replace(experiment, preset=experiment.preset.model_copy(update={"repetitive": None, "ilc": None}))


def build_ilc(experiment: Experiment) -> IterativeLearning:
    """The preset's learning controller; the model-based one inverts the reference response
    T of its loop model at the trial's FFT frequencies."""
    spec, rig = experiment.preset.ilc, experiment.rig
    dt = rig.period_s
    samples = int(round(spec.trial_s / dt))
    if spec.type in ("norm_optimal", "basis"):
        return build_lifted_ilc(experiment, samples)
    sensitivity = None
    if spec.type == "model":
        from runtime.design.ilc_lifted import model_sensitivity

        sensitivity = model_sensitivity(experiment, samples)
    return IterativeLearning(spec.type, samples, dt, kp=spec.kp, kd=spec.kd, lead=spec.lead_samples,
                             alpha=spec.alpha, q_cutoff_hz=spec.q_cutoff_hz, sensitivity=sensitivity)


def build_repetitive(experiment: Experiment) -> RepetitiveController | HarmonicCanceller:
    """The preset's repetitive controller; the harmonic one inverts the loop model's torque
    to velocity response at each harmonic."""
    spec, rig = experiment.preset.repetitive, experiment.rig
    dt = rig.period_s
    if spec.type == "plug_in":
        return RepetitiveController(int(round(spec.period_s / dt)), spec.gain, spec.lead_samples, dt)
    from runtime.design.loopmodel import harmonic_responses

    w0 = 2.0 * math.pi / spec.period_s
    responses = harmonic_responses(experiment, w0)
    return HarmonicCanceller(list(spec.orders), w0, [complex(r) for r in responses], spec.gain, dt)


def build_lifted_ilc(experiment: Experiment, samples: int) -> LiftedLearning:
    """Norm-optimal or basis-function ILC on the impulse response of the loop model's
    reference response T (runtime.design.ilc_lifted)."""
    from runtime.design.ilc_lifted import lifted_impulse_response, lifted_learning

    spec, rig = experiment.preset.ilc, experiment.rig
    h = lifted_impulse_response(experiment, samples)
    return lifted_learning(spec.type, h, samples, rig.period_s, weight=spec.weight, basis_count=spec.basis_count,
                           q_cutoff_hz=spec.q_cutoff_hz)
