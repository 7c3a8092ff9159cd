"""The console's own check of a tuning edit, before the runtime checks it again."""

from __future__ import annotations

import math

from console.link import ConsoleError
from console.status import Tunable
from runtime.config.sampling_rules import tuning_problem


class TuneRefused(ConsoleError):
    """A tuning edit the console will not send; the message says why."""


def check_value(text: str, tunable: Tunable, period_s: float | None = None) -> float:
    """Parse and bound-check a value typed for a tunable parameter.

    Args:
        text: what the operator typed.
        tunable: the parameter, with its bounds.
        period_s: the runtime's loop period, when its status gives it: a frequency must
            stay below the limit the loop can realise (runtime.config.sampling_rules).

    Returns:
        The value as a float, within [tunable.min, tunable.max].

    Raises:
        TuneRefused: not a number, not finite, beyond what the loop realises, or out of bounds.
    """
    try:
        value = float(text.strip())
    except ValueError:
        raise TuneRefused(f"{tunable.path}: {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise TuneRefused(f"{tunable.path}: {text.strip()} is not a finite number")
    unrealisable = tuning_problem(tunable.path, value, period_s) if period_s else None
    if unrealisable:  # the runtime's own words (it checks again)
        raise TuneRefused(unrealisable)
    if not tunable.min <= value <= tunable.max:
        raise TuneRefused(f"{tunable.path}={value:g} refused: allowed [{tunable.min:g}, {tunable.max:g}]")
    return value
