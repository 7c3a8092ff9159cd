"""Parametric fits in the frequency domain, weighted by the FRF's uncertainty.

Model (7) on single-input data: the sample maximum-likelihood estimator (Pintelon and
Schoukens, ch. 10): each bin contributes (Y - G U) / sqrt(var_Y + |G|^2 var_U -
2 Re(G^* cov_YU)) with the period means Y, U and their (co)variances, so that the noise on
the input (closed loop) is accounted for at the model's G, not at the noisy estimate.
Otherwise (the two-mass model, 2x2 data) weighted nonlinear least squares: each bin of each
FRF entry contributes (G_model - G) / sigma, the ML estimate given the FRF for Gaussian
errors. Real and imaginary parts are separate residuals, each scaled to unit variance
(scipy.optimize.least_squares). Positive parameters are fitted as logarithms; the delay in
milliseconds, bounded to [0, 20 T].

Parameter uncertainty: the covariance (J^T J)^{-1} of the linearised problem at the
optimum, scaled by the reduced chi-square when that exceeds 1 (a model error then
widens the bounds rather than being hidden).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from runtime.errors import IdentificationError
from runtime.ident.frf import SampleMeans
from runtime.ident.models import (
    MODEL7_NAMES,
    TWO_MASS_NAMES,
    model7_response,
    plant_of,
    two_mass_response,
)

_MAX_DELAY_PERIODS = 20
_GOOD_FIT_CHI2 = 2.0  # a start that reaches this reduced chi-square ends the search
_MAX_LOG = 60.0  # |log| of a parameter beyond which the optimiser has wandered off (e^60 ~ 1e26)


@dataclass(frozen=True)
class FitResult:
    """Fitted parameters (SI) with their standard deviations and the fit's quality."""

    structure: str  # "model_7" or "two_mass"
    params: dict[str, float]
    std: dict[str, float]
    chi2_reduced: float  # 2 cost / (2 F - n_params); about 1 when model and noise agree
    bins: int


@dataclass(frozen=True)
class _Problem:
    names: tuple[str, ...]
    response: Callable[[dict[str, float]], np.ndarray]  # -> (F, entries) complex
    data: np.ndarray  # (F, entries)
    std: np.ndarray  # (F, entries)
    period_s: float
    means: SampleMeans | None = None  # set: the sample ML cost of output 0 instead of the FRF's


def _ml_error(g: np.ndarray, m: SampleMeans) -> np.ndarray:
    """(Y - G U) / std(Y - G U) per bin, at the model's G."""
    var = m.var_y[:, 0] + np.abs(g) ** 2 * m.var_u - 2.0 * np.real(np.conj(g) * m.cov_yu[:, 0])
    return (m.y[:, 0] - g * m.u) / np.sqrt(np.maximum(var, 1e-300))


def _decode(x: np.ndarray, names: tuple[str, ...]) -> dict[str, float]:
    """Optimiser vector -> parameters: exp() of the logs, the delay from ms."""
    return {n: (float(v) * 1e-3 if n in ("delay_s", "network_delay_s") else math.exp(min(max(float(v), -_MAX_LOG), _MAX_LOG)))
            for n, v in zip(names, x)}


def _encode(p: dict[str, float], names: tuple[str, ...]) -> np.ndarray:
    return np.array([p[n] * 1e3 if n in ("delay_s", "network_delay_s") else math.log(p[n]) for n in names])


def _residuals(x: np.ndarray, problem: _Problem) -> np.ndarray:
    g = problem.response(_decode(x, problem.names))
    if problem.means is not None:
        error = _ml_error(g[:, 0], problem.means) * math.sqrt(2.0)
    else:
        error = (g - problem.data) / (problem.std / math.sqrt(2.0))
    out = np.concatenate([error.real.ravel(), error.imag.ravel()])
    return np.where(np.isfinite(out), out, 1e12)  # an unstable or overflowing trial point costs a lot


def _solve(problem: _Problem, starts: list[dict[str, float]], structure: str) -> FitResult:
    names = problem.names
    delay_at = [i for i, n in enumerate(names) if n in ("delay_s", "network_delay_s")]
    lower, upper = np.full(len(names), -np.inf), np.full(len(names), np.inf)
    lower[delay_at], upper[delay_at] = 0.0, _MAX_DELAY_PERIODS * problem.period_s * 1e3
    best = None
    for start in starts:
        x0 = np.clip(_encode(start, names), lower + 1e-9, upper - 1e-9)
        try:
            result = least_squares(_residuals, x0, args=(problem,), bounds=(lower, upper), x_scale="jac",
                                   max_nfev=400 * len(names))
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            continue  # this start led the optimiser astray; the others may not
        if best is None or result.cost < best.cost:
            best = result
        if 2.0 * best.cost / max(1, best.fun.size - len(names)) < _GOOD_FIT_CHI2:
            break  # noise-level residuals: the other starts cannot do meaningfully better
    if best is None or not np.isfinite(best.cost):
        raise IdentificationError(f"the {structure} fit did not converge from any start")
    return _result(best, problem, structure)


def _result(best, problem: _Problem, structure: str) -> FitResult:
    names = problem.names
    dof = max(1, best.fun.size - len(names))
    chi2 = 2.0 * best.cost / dof
    jac = best.jac
    try:
        cov = np.linalg.inv(jac.T @ jac) * max(1.0, chi2)
    except np.linalg.LinAlgError:
        cov = np.full((len(names), len(names)), np.nan)
    params = _decode(best.x, names)
    sd = np.sqrt(np.abs(np.diag(cov)))
    std = {n: (s * 1e-3 if n in ("delay_s", "network_delay_s") else params[n] * s) for n, s in zip(names, sd)}
    return FitResult(structure, params, {n: float(v) for n, v in std.items()}, float(chi2), problem.data.shape[0])


def initial_model7(w_rad_s: np.ndarray, g: np.ndarray, period_s: float) -> list[dict[str, float]]:
    """Starting points of the model (7) fit from the FRF's peak and dip.

    Raises:
        IdentificationError: no resonance above an anti-resonance in the band.
    """
    mag = np.abs(g)
    i_n = int(np.argmax(mag * w_rad_s))  # the rigid mode's 1/w slope removed
    if i_n == 0:
        raise IdentificationError("no resonance found in the band: widen f_max_hz")
    i_z = int(np.argmin(mag[:i_n] * w_rad_s[:i_n]))
    w_n, w_z = float(w_rad_s[i_n]), float(w_rad_s[i_z])
    low = w_rad_s < 0.5 * w_z
    inertia = float(np.median(1.0 / (w_rad_s[low] * mag[low]))) if low.any() else float(1 / (w_rad_s[0] * mag[0]))
    starts = []
    for tau1_s in (0.1, 1.0, 10.0):
        for xi in (0.01, 0.05):
            starts.append({"K": tau1_s * w_n**2 / (inertia * w_z**2), "tau1_s": tau1_s, "tau2_s": period_s,
                           "xi_z": xi, "w_z_rad_s": w_z, "xi_n": xi, "w_n_rad_s": w_n, "delay_s": period_s})
    return starts


def fit_model7(w_rad_s: np.ndarray, g: np.ndarray, std: np.ndarray, period_s: float,
               means: SampleMeans | None = None) -> FitResult:
    """Fit model (7) to the motor torque -> motor velocity FRF (F,) with its std (F,);
    with the sample `means` of that output and input, by sample maximum likelihood."""
    problem = _Problem(MODEL7_NAMES, lambda p: model7_response(p, period_s, w_rad_s)[:, None],
                       g[:, None], std[:, None], period_s, means)
    return _solve(problem, initial_model7(w_rad_s, g, period_s), "model_7")


def two_mass_from_model7(p: dict[str, float]) -> dict[str, float]:
    """Physical parameters that give model (7)'s poles and zeros (friction split evenly)."""
    ratio2 = (p["w_n_rad_s"] / p["w_z_rad_s"]) ** 2  # r^2 = 1 + Il/Im, eq. (4)
    inertia = p["tau1_s"] * ratio2 / p["K"]  # K/tau1 = r^2 / (Im + Il)
    friction = inertia / p["tau1_s"]
    im = inertia / ratio2
    il = inertia - im
    damping = max(2 * p["xi_z"] * p["w_z_rad_s"] * il - friction / 2, 1e-3 * friction)
    return {"motor_inertia_kg_m2": im, "load_inertia_kg_m2": il,
            "shaft_stiffness_nm_per_rad": il * p["w_z_rad_s"] ** 2, "shaft_damping_nm_s_per_rad": damping,
            "motor_viscous_friction_nm_s_per_rad": friction / 2, "load_viscous_friction_nm_s_per_rad": friction / 2,
            "current_loop_lag_s": p["tau2_s"], "network_delay_s": p["delay_s"]}


def fit_two_mass(w_rad_s: np.ndarray, g: np.ndarray, std: np.ndarray, columns: tuple[int, ...],
                 period_s: float, start: dict[str, float]) -> FitResult:
    """Fit the physical two-mass model to FRF entries g (F, 2, len(columns)).

    `columns` says which torques (0 motor, 1 load) the columns of g belong to.
    """
    cols = list(columns)

    def response(p: dict[str, float]) -> np.ndarray:
        return two_mass_response(plant_of(p), period_s, w_rad_s)[:, :, cols].reshape(len(w_rad_s), -1)

    problem = _Problem(TWO_MASS_NAMES, response, g.reshape(len(w_rad_s), -1), std.reshape(len(w_rad_s), -1),
                       period_s)
    return _solve(problem, [start], "two_mass")
