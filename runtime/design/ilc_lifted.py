"""Iterative learning control in the lifted (trial-as-a-vector) form (paper, section 4.4):
norm-optimal ILC and basis-function ILC, the same interface as runtime.blocks.ilc's
IterativeLearning (table, errors, record, learn, trial_rms).

The trial's loop from the learnt correction u (added to the position reference) to the
motor position is the lower-triangular Toeplitz matrix G of the loop model's impulse
response h (e = r - G u - ... : the error of trial j+1 is e_{j+1} = e_j - G (u_{j+1} - u_j)).

    norm-optimal:   u_{j+1} = u_j + (G'G + w I)^-1 G' e_j
                    minimises |e_{j+1}|^2 + w |u_{j+1} - u_j|^2 (Amann, Owens, Rogers 1996)
    basis-function: u = Psi theta,  theta_{j+1} = theta_j + (Psi'G'G Psi + w I)^-1 Psi'G' e_j
                    Psi: `count` Gaussian radial basis functions spread over the trial
                    (the same learning, with count parameters instead of one per sample)

w is given relative to the mean diagonal of G'G (or Psi'G'G Psi), so it does not depend on
the loop's gain. The learning matrix is built here, before the run; the learner
(runtime.blocks.ilc.LiftedLearning) applies it in `learn()` (between trials, never inside a
cycle): one matrix-vector product and the optional Q filter.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import toeplitz

from runtime.blocks.ilc import LiftedLearning
from runtime.config.load import Experiment
from runtime.design.models import design_plant


def lifted_matrix(impulse_response: np.ndarray, samples: int) -> np.ndarray:
    """G (samples, samples): G[i, k] = h[i - k] for i >= k, 0 above the diagonal."""
    h = np.zeros(samples)
    n = min(samples, len(impulse_response))
    h[:n] = impulse_response[:n]
    return toeplitz(h, np.zeros(samples))


def rbf_basis(samples: int, count: int) -> np.ndarray:
    """Psi (samples, count): Gaussians centred evenly over the trial, one spacing wide."""
    centres = np.linspace(0.0, samples - 1.0, count)
    width = (samples - 1.0) / max(count - 1, 1)
    k = np.arange(samples)[:, None]
    return np.exp(-0.5 * ((k - centres[None, :]) / width) ** 2)


def learning_matrix(g: np.ndarray, weight: float, basis: np.ndarray | None = None) -> np.ndarray:
    """The map from e_j to u_{j+1} - u_j (see the module docstring)."""
    gp = g if basis is None else g @ basis
    normal = gp.T @ gp
    w = weight * float(np.mean(np.diag(normal)))
    step = np.linalg.solve(normal + w * np.eye(normal.shape[0]), gp.T)
    return step if basis is None else basis @ step


def lifted_learning(kind: str, impulse_response: np.ndarray, samples: int, dt_s: float, *, weight: float = 1e-2,
                    basis_count: int = 50, q_cutoff_hz: float | None = None) -> LiftedLearning:
    """The learner of one trial of `samples` cycles with the learning matrix of `kind`."""
    if kind not in ("norm_optimal", "basis"):
        raise ValueError(f"unknown lifted ILC kind {kind!r}; expected norm_optimal or basis")
    if kind == "basis" and not 2 <= basis_count <= samples:
        raise ValueError(f"basis_count must lie in [2, {samples}] (the trial's samples), got {basis_count}")
    g = lifted_matrix(np.asarray(impulse_response, dtype=float), samples)
    basis = rbf_basis(samples, basis_count) if kind == "basis" else None
    return LiftedLearning(kind, learning_matrix(g, weight, basis), samples, dt_s, q_cutoff_hz)


def impulse_response_from(response: np.ndarray, samples: int) -> np.ndarray:
    """h[0..samples) from a loop's response at the rfft frequencies of 2*samples points
    (the loop must settle within the trial, or its tail wraps around)."""
    return np.fft.irfft(response, 2 * samples)[:samples]


def _reference_response(experiment: Experiment, samples: int) -> np.ndarray:
    """The loop model's reference response T at the trial's zero-padded FFT frequencies."""
    from runtime.design.loopmodel import loop_spec, reference_response  # python-control: build time only

    spec, dt = experiment.preset.ilc, experiment.rig.period_s
    plant = design_plant(spec.model, experiment.rig, experiment.preset_path)
    w = 2.0 * np.pi * np.fft.rfftfreq(2 * samples, dt)
    return reference_response(plant, loop_spec(experiment.preset, dt), dt, w)


def model_sensitivity(experiment: Experiment, samples: int) -> np.ndarray:
    """The model-based ILC's regularised inverse of T: 1/this = conj(T)/(|T|^2 + eps^2)."""
    t = _reference_response(experiment, samples)
    eps = 1e-3 * np.max(np.abs(t))
    return (np.abs(t) ** 2 + eps * eps) / np.conj(t)


def lifted_impulse_response(experiment: Experiment, samples: int) -> np.ndarray:
    """h[0..samples) of the loop model's reference response, for the lifted matrix."""
    return impulse_response_from(_reference_response(experiment, samples), samples)
