"""Which keys may act, when: the rules that keep a key meant for an input, or a stray
second `q`, from reaching the bench."""

from __future__ import annotations

import time
from typing import Callable

INPUT_ACTIONS = frozenset({"estop", "leave_input", "focus_next", "focus_previous"})
"""The app's actions a key may fire while an input has focus: the E-stop, Escape to
leave the input, and Tab / shift+Tab to the next / previous field (the start dialog's
gains and overrides are reached no other way from the keyboard). Everything else (a,
x, s, R, q, the tab digits) is text there."""

QUIT_CONFIRM_S = 3.0
"""How long a first `q` during a run waits for the second."""


class QuitConfirm:
    """Two presses of q in a row, within `window_s`, quit during a run.

    Any other key, or the window running out, re-arms it: one q in one run never makes
    a single q quit later.

    Args:
        window_s: how long the first press counts.
        clock: monotonic seconds.
    """

    def __init__(self, window_s: float = QUIT_CONFIRM_S, clock: Callable[[], float] = time.monotonic) -> None:
        self.window_s = window_s
        self.clock = clock
        self._first_at: float | None = None

    def press(self) -> bool:
        """A q press: True if it is the confirming second one."""
        now = self.clock()
        if self._first_at is not None and now - self._first_at <= self.window_s:
            self._first_at = None
            return True
        self._first_at = now
        return False

    def disarm(self) -> None:
        """Another key came between: the next q is a first one again."""
        self._first_at = None

    @property
    def armed(self) -> bool:
        return self._first_at is not None and self.clock() - self._first_at <= self.window_s
