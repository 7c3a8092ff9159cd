"""The lesson metrics of a preset (its `lesson:` list), computed after the run from the
recorded signals and, for the model metrics, from the linear model of its loop.

Signal metrics, on x = signal - minus over [from_s, to_s]:
    mean, rms, peak (max |x|)
    vibration_rms        RMS of x after removing its least-squares line (residual vibration)
    dominant_frequency   rad/s of the largest peak of the spectrum of the detrended x
    decay_damping        damping ratio from the envelope's exponential decay (Hilbert envelope):
                         sigma = -slope of log(envelope), zeta = sigma / sqrt(sigma^2 + w^2)
Model metrics (runtime.course.loopmodel, the rig's plant):
    largest_stable_gain  velocity kp [N*m*s/rad] (ki/kp kept) at the stability limit
    best_damping         the best damping of the flexible mode over kp in (0, kp_max]
    closed_loop_damping, closed_loop_frequency   of the least damped flexible mode at the preset's gains
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.signal import hilbert

from runtime.config.load import Experiment
from runtime.config.schema import LessonMetric


def _window(metric: LessonMetric, signals: dict[str, np.ndarray], duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    t = signals["time_s"]
    to_s = metric.to_s if metric.to_s is not None else duration_s
    keep = (t >= metric.from_s) & (t <= to_s)
    x = signals[metric.signal][keep]
    if metric.minus is not None:
        x = x - signals[metric.minus][keep]
    return t[keep], x


def detrend(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """x minus its least-squares straight line."""
    if len(x) < 3:
        return x - np.mean(x) if len(x) else x
    slope, offset = np.polyfit(t - t[0], x, 1)
    return x - (offset + slope * (t - t[0]))


def dominant_frequency_rad_s(t: np.ndarray, x: np.ndarray) -> float:
    """Frequency [rad/s] of the largest spectral peak (Hann window, 16x zero padding,
    parabolic interpolation of the peak)."""
    if len(x) < 8:
        return math.nan
    dt = float(t[1] - t[0])
    y = detrend(t, x) * np.hanning(len(x))
    n = 16 * len(x)
    spectrum = np.abs(np.fft.rfft(y, n))
    k = int(np.argmax(spectrum[1:])) + 1
    if 1 <= k < len(spectrum) - 1:
        a, b, c = np.log(spectrum[k - 1:k + 2] + 1e-300)
        k = k + 0.5 * (a - c) / (a - 2 * b + c)
    return float(2.0 * math.pi * k / (n * dt))


def decay_damping(t: np.ndarray, x: np.ndarray) -> float:
    """Damping ratio of the dominant oscillation from its envelope's decay."""
    if len(x) < 16:
        return math.nan
    y = detrend(t, x)
    envelope = np.abs(hilbert(y))
    edge = max(1, len(y) // 10)  # the Hilbert envelope is unreliable at the window's ends
    tt, ee = t[edge:-edge], envelope[edge:-edge]
    if len(ee) < 4 or np.any(ee <= 0):
        return math.nan
    sigma = -np.polyfit(tt, np.log(ee), 1)[0]
    w = dominant_frequency_rad_s(t, x)
    return float(sigma / math.hypot(sigma, w))


def _signal_metric(metric: LessonMetric, t: np.ndarray, x: np.ndarray) -> float:
    if len(x) == 0:
        return math.nan
    kind = metric.type
    if kind == "mean":
        return float(np.mean(x))
    if kind == "rms":
        return float(np.sqrt(np.mean(x * x)))
    if kind == "peak":
        return float(np.max(np.abs(x)))
    if kind == "vibration_rms":
        y = detrend(t, x)
        return float(np.sqrt(np.mean(y * y)))
    if kind == "dominant_frequency":
        return dominant_frequency_rad_s(t, x)
    return decay_damping(t, x)


def _model_metric(metric: LessonMetric, experiment: Experiment) -> float:
    from runtime.course import loopmodel  # python-control: only when a preset asks

    plant, dt = experiment.rig.plant, experiment.rig.period_s
    spec = loopmodel.loop_spec(experiment.preset, dt)
    if metric.type == "largest_stable_gain":
        return loopmodel.largest_stable_gain(plant, spec, dt, metric.kp_max)
    if metric.type == "best_damping":
        return loopmodel.best_damping(plant, spec, dt, metric.kp_max)[1]
    w, damping = loopmodel.flexible_mode(plant, spec, dt)
    return damping if metric.type == "closed_loop_damping" else w


def lesson_metrics(experiment: Experiment, signals: dict[str, np.ndarray]) -> dict[str, Any]:
    """name -> value of every lesson metric of the preset (NaN becomes None)."""
    out: dict[str, Any] = {}
    duration = experiment.preset.duration_s
    for metric in experiment.preset.lesson:
        if metric.signal is not None:
            value = _signal_metric(metric, *_window(metric, signals, duration))
        else:
            value = _model_metric(metric, experiment)
        out[metric.name] = None if not math.isfinite(value) else value
    return out
