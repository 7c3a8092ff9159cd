"""The trip / braking banner: full width, on every screen, while the bench is tripped or
braking; the reason in words with units and what resets it. It is not the `^E E-STOP` key
hint of the state bar (always there): it appears only when something happened."""

from __future__ import annotations

from rich.text import Text
from textual.widget import Widget

from console.status import StatusView


def banner_lines(view: StatusView) -> tuple[str, str] | None:
    """(headline, what to do) while tripped or braking; None otherwise."""
    if not view.connected:
        return None
    if view.tripped:
        reason = view.trip_reason or "a trip latched (4 Health: the interlock table)"
        later = len(view.trips) - 1
        more = f"  (+{later} later fault{'s' * (later > 1)}: 4 Health)" if later > 0 else ""
        head = f"!! TRIPPED{' - BRAKING' if view.torque_on else ''} !! {reason}{more}"
        if view.torque_on:
            return head, "braking to standstill, then torque off - R resets once the bench stands still"
        return head, "torque off - R resets once the bench stands still (cause gone: 4 Health)"
    if view.state == "stopping":
        return "!! STOPPING !! braking to standstill", "torque off once both axes stand still; ctrl+e E-stop"
    return None


class Banner(Widget):
    """Two lines across the screen, shown only while `banner_lines` has something to say.
    Monochrome terminals (NO_COLOR, vt100) get it as bold black on white (app.tcss `.-mono`)."""

    DEFAULT_CSS = """
    Banner { height: auto; display: none; }
    """

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(id=id)
        self._lines: tuple[str, str] | None = None

    def show(self, view: StatusView) -> None:
        lines = banner_lines(view)
        if lines == self._lines:
            return
        self._lines = lines
        self.display = lines is not None
        self.refresh(layout=True)

    @property
    def text(self) -> str:
        return "\n".join(self._lines) if self._lines else ""

    def render(self) -> Text:
        return Text(self.text, style="bold")
