"""Checks of a preset's frequencies and time constants against its rig's loop period
(DESIGN 3): a value the sampled loop cannot realise is refused when the preset is loaded,
not when a block is built, and not never, where the block would quietly realise another
filter. Every problem is one line naming the file, the field path and what is allowed.

The Nyquist frequency of a rig is f_N = 1 / (2 period_s) [Hz], pi / period_s [rad/s].
Each rule follows from how runtime/blocks discretises the field (docs/safety.md has the table):

- Tustin with prewarping (lowpass2, notch, biquad; runtime/blocks/filters.py, biquad.py):
  c = tan(w dt / 2) is infinite at f_N and negative beyond it, so the prewarp frequency
  must lie below f_N. Tustin maps every continuous frequency into (0, f_N): a biquad's
  poles asked at or above f_N would be realised at another frequency, so they too.
- ZOH-exact first-order lags (lowpass1, encoder velocity, the PID's derivative filter,
  the DOB's Q): a = 1 - exp(-2 pi fc dt) lies in (0, 1) for every cutoff, the filter is
  stable and exact for a held input; above f_N it is close to a pass-through, as the
  continuous filter is over the loop's band. No rule (the shipped presets use 500 Hz
  and 2 kHz at 1 kHz).
- Matched poles z = exp(s dt) (state_feedback.poles): a pair whose damped frequency
  reaches f_N folds onto another pair; real poles map into (0, 1) for any frequency.
- Input shapers: impulses half a damped period apart; at f_N that is one loop period, and
  the sampled reference no longer separates them.
- Sampled sinusoids and spectra (repetitive harmonics, the ILC's digital Butterworth Q,
  the lesson metrics' high-pass and spectral peak, the robust weights of a continuous
  synthesis that Tustin maps into (0, f_N)): a frequency at or above f_N has no sampled
  counterpart.
- The position P loop of the cascade integrates the velocity over a period: with a
  perfect velocity loop its open loop is kp dt / (z - 1), whose crossover reaches f_N
  (and whose closed-loop pole 1 - kp dt reaches z = -1) at kp = 2 / period_s. The same
  rule refuses a live tuning (`tuning_problem`: the loop's set command and the console).
- Delay lines: the plug-in repetitive controller needs a period of at least 4 samples
  and its lead within it; the DOB's nominal delay at most one period.

Identification bands are checked in runtime/ident/design.py (`excitation_problems`).
"""

from __future__ import annotations

import math
from typing import Any

from runtime.config import schema
from runtime.config.schema import Preset, Rig

_FILTER_FIELDS = ("controller.feedback_filter", "controller.torque_filter", "prefilter", "measurement_filter",
                  "control_filter")
_POSITION_KP = "controller.position.kp"
_POSITION_KP_WHY = "where the position loop's crossover reaches the Nyquist frequency"


def nyquist_hz(rig: Rig) -> float:
    return 0.5 / rig.period_s


def position_kp_limit(period_s: float) -> float:
    """The largest position-loop gain [1/s] (exclusive) the loop at `period_s` realises."""
    return 2.0 / period_s


def sampling_problems(preset: Preset, rig: Rig, source: str) -> list[str]:
    """One line per frequency or time constant of `preset` that its rig's loop cannot realise."""
    problems = []
    for field in _FILTER_FIELDS:
        problems += filter_problems(_get(preset, field), field, rig, source)
    problems += _position_problems(preset, rig, source)
    problems += _shaper_problems(preset.shaper, rig, source)
    problems += _ilc_problems(preset.ilc, rig, source)
    problems += _repetitive_problems(preset.repetitive, rig, source)
    problems += _pole_problems(preset.state_feedback, rig, source)
    problems += _robust_problems(preset.robust, rig, source)
    problems += _lesson_problems(preset.lesson, rig, source)
    return problems


def filter_problems(spec: Any, field: str, rig: Rig, source: str) -> list[str]:
    """The Tustin filters' frequencies (lowpass2, notch, biquad) against the Nyquist frequency."""
    if isinstance(spec, schema.LowPass2):
        names = ("cutoff_hz",)
    elif isinstance(spec, schema.NotchFilter):
        names = ("frequency_hz",)
    elif isinstance(spec, schema.BiquadFilter):
        names = ("zero_frequency_hz", "pole_frequency_hz")
    else:  # none, or lowpass1: exact ZOH at any cutoff
        return []
    why = f"the Tustin discretisation of a {spec.type} cannot realise it"
    return [line for name in names
            for line in _below_nyquist(source, f"{field}.{name}", getattr(spec, name), rig, why)]


def dob_delay_problems(plant: schema.PlantParams, model: str | None, rig: Rig, source: str) -> list[str]:
    """The disturbance observer's nominal delay (runtime.blocks.dob) spans at most one loop
    period: the command in flight is one sample, shared between two periods. Called by the
    course's checks, which load the model file the observer is designed on."""
    delay_s = plant.network_delay_s
    if delay_s <= rig.period_s:
        return []
    owner = f"model {model}" if model is not None else f"rig {rig.name}"
    return [(f"{source}: disturbance_observer: network_delay_s {delay_s!r} s of {owner} is longer than one "
             f"loop period of rig {rig.name} ({rig.period_s:g} s): the observer's nominal model holds at most "
             f"one period of delay (allowed: network_delay_s <= {rig.period_s:g} s)")]


def tuning_problem(path: str, value: float, period_s: float) -> str | None:
    """Why a live tuning of `path` to `value` cannot be realised at `period_s`, or None."""
    if path == _POSITION_KP and value >= position_kp_limit(period_s):
        limit = position_kp_limit(period_s)
        return (f"{path}={value!r} refused: at or above 2 / period_s = {limit:g} 1/s, {_POSITION_KP_WHY} "
                f"(allowed: below {limit:g} 1/s)")
    return None


def _below_nyquist(source: str, field: str, value_hz: float, rig: Rig, why: str, shown: str = "") -> list[str]:
    limit = nyquist_hz(rig)
    if value_hz < limit:
        return []
    return [(f"{source}: {field}: {shown or f'{value_hz!r} Hz'} is at or above the Nyquist frequency {limit:g} Hz "
             f"of rig {rig.name} (period_s {rig.period_s:g} s): {why} (allowed: below {limit:g} Hz)")]


def _position_problems(preset: Preset, rig: Rig, source: str) -> list[str]:
    limit = position_kp_limit(rig.period_s)
    where = f"at or above 2 / period_s = {limit:g} 1/s of rig {rig.name}, {_POSITION_KP_WHY}"
    problems = []
    position = getattr(preset.controller, "position", None)
    if position is not None and position.kp >= limit:
        problems.append(f"{source}: {_POSITION_KP}: {position.kp!r} is {where} (allowed: below {limit:g} 1/s)")
    bounds = preset.tunable.get(_POSITION_KP)
    if bounds is not None and bounds.max >= limit:
        problems.append(f"{source}: tunable.{_POSITION_KP}.max: {bounds.max!r} is {where} "
                        f"(allowed: below {limit:g} 1/s)")
    return problems


def _shaper_problems(spec: schema.ShaperSpec | None, rig: Rig, source: str) -> list[str]:
    if spec is None or spec.frequency_hz is None:  # closed-loop mode: the loop model's mode, below f_N
        return []
    damping = spec.damping or 0.0
    damped_hz = spec.frequency_hz * (1.0 + spec.frequency_error) * math.sqrt(1.0 - damping * damping)
    shown = (f"{spec.frequency_hz!r} Hz (damped design frequency {damped_hz:.6g} Hz, with frequency_error "
             f"{spec.frequency_error:g} and damping {damping:g})")
    why = "its impulses, half a damped period apart, would fall within one loop period"
    return _below_nyquist(source, "shaper.frequency_hz", damped_hz, rig, why, shown)


def _ilc_problems(spec: schema.IlcSpec | None, rig: Rig, source: str) -> list[str]:
    if spec is None or spec.q_cutoff_hz is None:
        return []
    return _below_nyquist(source, "ilc.q_cutoff_hz", spec.q_cutoff_hz, rig,
                          "a digital low-pass has no cutoff there")


def _repetitive_problems(spec: schema.RepetitiveSpec | None, rig: Rig, source: str) -> list[str]:
    if spec is None:
        return []
    if spec.type == "plug_in":
        return _plug_in_problems(spec, rig, source)
    problems = []
    for n, order in enumerate(spec.orders):
        shown = f"{order} (harmonic at {order / spec.period_s:.6g} Hz of period_s {spec.period_s:g} s)"
        problems += _below_nyquist(source, f"repetitive.orders.{n}", order / spec.period_s, rig,
                                   "a sampled harmonic there aliases onto a lower one", shown)
    return problems


def _plug_in_problems(spec: schema.RepetitiveSpec, rig: Rig, source: str) -> list[str]:
    # the internal model is a delay line of N = round(period_s / period) samples (runtime.blocks.repetitive)
    samples = round(spec.period_s / rig.period_s)
    if samples < 4:
        return [(f"{source}: repetitive.period_s: {spec.period_s!r} s is {samples} loop periods of rig {rig.name} "
                 f"(period_s {rig.period_s:g} s, rounded); the plug-in internal model needs at least 4 "
                 f"(allowed: at least {4 * rig.period_s:g} s)")]
    if spec.lead_samples > samples - 2:
        return [(f"{source}: repetitive.lead_samples: {spec.lead_samples} is more than the period of {samples} "
                 f"samples allows (allowed: at most {samples - 2})")]
    return []


def _pole_problems(spec: schema.StateFeedbackSpec | None, rig: Rig, source: str) -> list[str]:
    if spec is None or spec.type != "poles":
        return []
    problems = []
    for n, pole in enumerate(spec.poles):
        if pole.damping >= 1.0:  # a real pole at -w: z = exp(-w dt) in (0, 1) for any w
            continue
        damped_hz = pole.frequency_hz * math.sqrt(1.0 - pole.damping ** 2)
        shown = f"{pole.frequency_hz!r} Hz (damped frequency {damped_hz:.6g} Hz at damping {pole.damping:g})"
        problems += _below_nyquist(source, f"state_feedback.poles.{n}.frequency_hz", damped_hz, rig,
                                   "z = exp(s period_s) folds the pair onto a lower one", shown)
    return problems


def _robust_problems(spec: schema.RobustSpec | None, rig: Rig, source: str) -> list[str]:
    if spec is None:
        return []
    why = "the continuous synthesis' weight has no counterpart in the Tustin-discretised controller"
    return [line for name in ("bandwidth_rad_s", "control_rolloff_rad_s")
            for line in _below_nyquist_rad_s(source, f"robust.{name}", getattr(spec, name), rig, why)]


def _lesson_problems(metrics: list, rig: Rig, source: str) -> list[str]:
    why = "the recording, one sample per loop period, holds no frequency there"
    return [line for n, metric in enumerate(metrics) if getattr(metric, "above_rad_s", 0.0) > 0.0
            for line in _below_nyquist_rad_s(source, f"lesson.{n}.above_rad_s", metric.above_rad_s, rig, why)]


def _below_nyquist_rad_s(source: str, field: str, value_rad_s: float, rig: Rig, why: str) -> list[str]:
    limit = math.pi / rig.period_s
    if value_rad_s < limit:
        return []
    return [(f"{source}: {field}: {value_rad_s!r} rad/s is at or above the Nyquist frequency {limit:.7g} rad/s "
             f"(pi / period_s) of rig {rig.name}: {why} (allowed: below {limit:.7g} rad/s)")]


def _get(preset: Preset, dotted: str) -> Any:
    node: Any = preset
    for part in dotted.split("."):
        node = getattr(node, part, None)
    return node
