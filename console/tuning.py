"""The console's own check of a tuning edit, before the runtime checks it again."""

from __future__ import annotations

import math

from console.link import ConsoleError
from console.status import Tunable


class TuneRefused(ConsoleError):
    """A tuning edit the console will not send; the message says why."""


def check_value(text: str, tunable: Tunable) -> float:
    """Parse and bound-check a value typed for a tunable parameter.

    Args:
        text: what the operator typed.
        tunable: the parameter, with its bounds.

    Returns:
        The value as a float, within [tunable.min, tunable.max].

    Raises:
        TuneRefused: not a number, not finite, or out of bounds.
    """
    try:
        value = float(text.strip())
    except ValueError:
        raise TuneRefused(f"{tunable.path}: {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise TuneRefused(f"{tunable.path}: {text.strip()} is not a finite number")
    if not tunable.min <= value <= tunable.max:
        raise TuneRefused(f"{tunable.path}={value:g} refused: allowed [{tunable.min:g}, {tunable.max:g}]")
    return value
