"""Step-response metrics that judge an experiment, computed from recorded signals.

Per axis, over the preset's metrics window [from_s, to_s]: rise time (10 % to 90 %
of the reference change), overshoot (beyond the final reference, in % of the
change), settling time (from the window start until the signal stays within
`settle_band` of the change around the final reference) and the RMS tracking error.
"""

from __future__ import annotations

import math

import numpy as np

from runtime.config.schema import MetricsSettings


def step_metrics(time_s: np.ndarray, reference: np.ndarray, signal: np.ndarray,
                 settle_band: float, start: float | None = None) -> dict[str, float | None]:
    """Metrics of one signal following one reference over the given samples.

    `start` is the reference just before the window (the step's origin); by default
    the first reference sample of the window."""
    error = reference - signal
    rms = float(np.sqrt(np.mean(error**2))) if len(error) else math.nan
    result: dict[str, float | None] = {"rms_error": rms, "rise_time_s": None,
                                       "overshoot_pct": None, "settling_time_s": None}
    if len(time_s) < 2:
        return result
    start = float(reference[0]) if start is None else start
    final = float(reference[-1])
    change = final - start
    if abs(change) < 1e-12:
        return result
    progress = (signal - start) / change  # 0 at the start, 1 at the final reference
    result["rise_time_s"] = _rise_time(time_s, progress)
    result["overshoot_pct"] = max(0.0, float(np.max(progress)) - 1.0) * 100.0
    outside = np.nonzero(np.abs(progress - 1.0) > settle_band)[0]
    if len(outside) == 0:
        result["settling_time_s"] = 0.0
    elif outside[-1] < len(time_s) - 1:
        result["settling_time_s"] = float(time_s[outside[-1] + 1] - time_s[0])
    return result


def _rise_time(time_s: np.ndarray, progress: np.ndarray) -> float | None:
    above_10 = np.nonzero(progress >= 0.1)[0]
    above_90 = np.nonzero(progress >= 0.9)[0]
    if len(above_10) == 0 or len(above_90) == 0:
        return None
    return float(time_s[above_90[0]] - time_s[above_10[0]])


def experiment_metrics(kind: str, signals: dict[str, np.ndarray], settings: MetricsSettings,
                       duration_s: float) -> dict[str, dict[str, float | None]]:
    """Metrics of the motor and the load axis of a velocity or position experiment."""
    t = signals["time_s"]
    to_s = settings.to_s if settings.to_s is not None else duration_s
    window = (t >= settings.from_s) & (t <= to_s)
    quantity = "velocity_rad_s" if kind in ("velocity", "identify") else "position_rad"
    full_reference = signals[f"reference.{quantity}"]
    first = int(np.argmax(window)) if window.any() else 0
    origin = float(full_reference[first - 1]) if first > 0 else None  # the value the step leaves
    return {axis: step_metrics(t[window], full_reference[window], signals[f"{axis}.{quantity}"][window],
                               settings.settle_band, origin)
            for axis in ("motor", "load")}


def timing_stats(lateness_us: np.ndarray, compute_us: np.ndarray) -> dict[str, float]:
    """Percentiles of the loop's wake-up lateness and compute time."""
    if len(lateness_us) == 0:
        return {}
    p50, p99 = np.percentile(lateness_us, [50, 99])
    c50, c99 = np.percentile(compute_us, [50, 99])
    return {"lateness_p50_us": float(p50), "lateness_p99_us": float(p99),
            "lateness_max_us": float(np.max(lateness_us)),
            "compute_p50_us": float(c50), "compute_p99_us": float(c99),
            "compute_max_us": float(np.max(compute_us))}
