"""The lesson figures of a run as {measured, predicted, unit} (issue 14).

Every signal figure (mean, rms, peak, vibration_rms, periodic_rms, dominant_frequency,
decay_damping, natural_frequency) is predicted by the SAME metric over the same window
(runtime.course.lessons) applied to the predicted signals: the loop model's linear response
to the run's own reference and disturbance (runtime.design.predicted, which says what the
linear model leaves out). A damping or frequency figure also carries `model_mode`, the
closed-loop mode of the loop analysis nearest the measured frequency. Where nothing is
predicted (a controller the loop model does not hold, a channel the prediction lacks, a
metric undefined on the predicted signals) `predicted` is None and `why_no_prediction` says
why. A figure the model alone gives (the largest stable gain of the model, the closed-loop
damping at the preset's gains, the design norms) is not measured: its name says so
("model_" first) and `measured` is None.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from runtime.config.load import Experiment
from runtime.config.schema import SignalMetric

if TYPE_CHECKING:
    from runtime.design.predicted import Prediction

_MODE_FIGURES = frozenset({"decay_damping", "natural_frequency", "dominant_frequency"})
_MODEL_UNITS = {"largest_stable_gain": "N*m*s/rad", "closed_loop_frequency": "rad/s",
                "resonance_ratio_optimum": "-"}
_SIGNAL_UNITS = (("_rad_s", "rad/s"), ("_rad", "rad"), ("_nm", "N*m"))


def unit_of(metric: Any) -> str:
    """The unit of a lesson figure, from its type (and, for signal figures, its signal)."""
    kind = metric.type
    if kind in ("decay_damping",) or kind.endswith("damping") or kind in ("trial_improvement",):
        return "-"
    if kind in ("natural_frequency", "dominant_frequency"):
        return "rad/s"
    if kind in _MODEL_UNITS:
        return _MODEL_UNITS[kind]
    signal = getattr(metric, "signal", None) or ""
    return next((unit for suffix, unit in _SIGNAL_UNITS if signal.endswith(suffix)), "-")


def nearest_mode(modes: tuple[tuple[float, float], ...], frequency_rad_s: float) -> tuple[float, float] | None:
    """The (frequency, damping) of `modes` nearest `frequency_rad_s` on a log scale."""
    if not modes or not (isinstance(frequency_rad_s, float) and math.isfinite(frequency_rad_s) and frequency_rad_s > 0):
        return None
    return min(modes, key=lambda m: abs(math.log(m[0] / frequency_rad_s)) if m[0] > 0 else math.inf)


def _measured_frequency(metric: SignalMetric, signals: dict, experiment: Experiment) -> float:
    """The frequency of the oscillation the metric judges, from the run (the fit's or the spectrum's)."""
    from runtime.course import lessons

    t, x = lessons._window(metric, signals, experiment.preset.duration_s)  # noqa: SLF001 - the same window
    if len(x) == 0:
        return math.nan
    if metric.type == "dominant_frequency":
        return lessons.dominant_frequency_rad_s(t, x, metric.above_rad_s)
    return lessons.fit_damped_oscillation(t, x, metric.above_rad_s)[0]


def lesson_figures(experiment: Experiment, lesson: dict[str, Any], signals: dict) -> dict[str, dict[str, Any]]:
    """name -> {measured, predicted, unit} (and why_no_prediction, model_mode where they
    apply) of every lesson metric whose value is a number."""
    signal_metrics = [m for m in experiment.preset.lesson if isinstance(m, SignalMetric)]
    trial_metrics = any(m.type in ("trial_rms", "trial_improvement") for m in experiment.preset.lesson)
    prediction = _prediction(experiment, signals) if signal_metrics or trial_metrics else None
    modes = _model_modes(experiment) if any(m.type in _MODE_FIGURES for m in signal_metrics) else None
    out: dict[str, dict[str, Any]] = {}
    for metric in experiment.preset.lesson:
        value = lesson.get(metric.name)
        if metric.type in ("trial_rms", "trial_improvement"):
            out[metric.name] = trial_figure(metric, value, prediction, experiment)
            continue
        if isinstance(value, list):  # tables stay in `lesson`
            continue
        unit = unit_of(metric)
        if isinstance(metric, SignalMetric):
            out[metric.name] = _signal_figure(metric, value, unit, prediction, experiment)
            if modes is not None and metric.type in _MODE_FIGURES:
                mode = nearest_mode(modes, _measured_frequency(metric, signals, experiment))
                out[metric.name]["model_mode"] = (None if mode is None else
                                                  {"frequency_rad_s": mode[0], "damping": mode[1]})
        else:
            name = metric.name if metric.name.startswith("model_") else f"model_{metric.name}"
            out[name] = {"measured": None, "predicted": value, "unit": unit}
    return out


def trial_figure(metric: Any, value: Any, prediction: Prediction | None, experiment: Experiment) -> dict[str, Any]:
    """A per-trial figure (the RMS error of every ILC trial, or first over last): the same
    metric on the predicted run (runtime.design.predicted_learning), trial by trial."""
    from runtime.course import lessons

    signal = metric.signal or "error.position_rad"
    unit = "-" if metric.type == "trial_improvement" else next((u for suffix, u in _SIGNAL_UNITS if signal.endswith(suffix)), "-")
    figure: dict[str, Any] = {"measured": value, "predicted": None, "unit": unit}
    if prediction is None or prediction.why_not is not None:
        figure["why_no_prediction"] = prediction.why_not if prediction is not None else "nothing was predicted"
        return figure
    rms = lessons.trial_rms(experiment, prediction.signals, signal)
    if metric.type == "trial_rms":
        figure["predicted"] = rms
    elif len(rms) > 1 and rms[-1] > 0:
        figure["predicted"] = rms[0] / rms[-1]
    figure["predicted_on"] = prediction.model
    return figure


def _prediction(experiment: Experiment, signals: dict) -> Prediction:
    """The predicted signals over the recorded cycles, from where the bench stood at the start."""
    from runtime.design.analysis import predict_signals  # python-control: only after a lesson run

    cycles = len(signals["time_s"])
    origin = (float(signals["motor.position_rad"][0]), float(signals["load.position_rad"][0])) if cycles else (0.0, 0.0)
    return predict_signals(experiment, cycles, origin)


def predicted_figure(metric: SignalMetric, prediction: Prediction, duration_s: float) -> tuple[float | None, str | None]:
    """(the metric on the predicted signals, None) or (None, why there is none)."""
    from runtime.course import lessons

    if prediction.why_not is not None:
        return None, prediction.why_not
    missing = [c for c in (metric.signal, metric.minus) if c is not None and c not in prediction.signals]
    if missing:
        return None, f"the loop model predicts no {missing[0]}"
    value = lessons._signal_metric(metric, *lessons._window(metric, prediction.signals, duration_s))  # noqa: SLF001
    if not math.isfinite(value):
        return None, f"{metric.type} is not defined on the predicted signals (no oscillation to fit in the window?)"
    return value, None


def _signal_figure(metric: SignalMetric, value: Any, unit: str, prediction: Prediction | None,
                   experiment: Experiment) -> dict[str, Any]:
    predicted, why = predicted_figure(metric, prediction, experiment.preset.duration_s)
    figure: dict[str, Any] = {"measured": value, "predicted": predicted, "unit": unit}
    if why is not None:
        figure["why_no_prediction"] = why
    else:
        figure["predicted_on"] = prediction.model
    return figure


def _model_modes(experiment: Experiment) -> tuple[tuple[float, float], ...] | None:
    """The closed-loop modes of the loop analysis, None when the loop model does not hold it."""
    from runtime.design.analysis import analyze  # python-control: only after a lesson run

    analysis = analyze(experiment, points=300)
    return analysis.modes if analysis.covered else None


def add_baseline(figures: dict[str, dict[str, Any]], baseline: dict[str, dict[str, Any]] | None) -> None:
    """Give every figure `baseline`: the same figure on the baseline run (runtime.paired),
    its measured value, or for a model figure the model's value for the baseline's loop;
    None when the baseline did not run or has no such figure."""
    for name, figure in figures.items():
        other = (baseline or {}).get(name)
        column = "predicted" if name.startswith("model_") else "measured"
        figure["baseline"] = None if other is None else other.get(column)
