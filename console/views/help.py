"""Help: every key of the console, everywhere and per screen (`?` or F1; Escape closes).

The lists are built from the bindings themselves (the app's and each view's), plus the
keys a view handles without a binding (the arrows of a list, Enter, Escape), so a new
binding is in the help without anyone remembering to add it."""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Static

KEY_NAMES = {"ctrl+e": "ctrl+e", "question_mark": "?", "f1": "F1", "escape": "Esc", "space": "space",
             "ctrl+p": "ctrl+p", "tab": "Tab", "shift+tab": "shift+Tab"}

SCREEN_KEYS: dict[str, tuple[tuple[str, str], ...]] = {
    "1 Presets": (("up/down", "choose a preset (its file and checks show beside it)"), ("s", "start it"),
                  ("Enter", "start dialog: duration and overrides, defaults filled; Tab to the next field, "
                            "Enter starts, Esc cancels")),
    "2 Run": (("p", "next group of plots (velocity, position, torque)"), ("x / a", "stop (brake) / abort")),
    "3 Tune": (("up/down", "choose a parameter"), ("Enter", "edit it; Enter again applies the value"),
               ("Esc", "leave the value field, nothing applied")),
    "4 Health": (("v", "viewer URL field: Enter forwards the run (or, at rest, the next one) to that viewer"),
                 ("V", "stop forwarding to the viewer"), ("Esc", "leave the URL field")),
    "5 Demo": (("up/down", "choose a demo"), ("Enter", "play it")),
}
"""Keys a view takes without an app binding (or that matter most there)."""


def key_name(binding: Binding) -> str:
    return ", ".join(KEY_NAMES.get(k.strip(), k.strip()) for k in binding.key.split(","))


def help_text(app_bindings: list[Binding], view_bindings: dict[str, list[Binding]]) -> Text:
    """Everywhere keys from `app_bindings`, then per screen its keys and `view_bindings`."""
    text = Text("keys everywhere\n", style="b")
    for b in app_bindings:
        text.append(f"  {key_name(b):<12} {b.description or b.action}\n")
    text.append(f"  {'ctrl+p':<12} command palette: every action by name\n")
    for screen, keys in SCREEN_KEYS.items():
        text.append(f"\n{screen}\n", style="b")
        for key, what in keys:
            text.append(f"  {key:<12} {what}\n")
        for b in view_bindings.get(screen, []):
            text.append(f"  {key_name(b):<12} {b.description}\n")
    text.append("\nEsc or ? closes this help", style="b")
    return text


class HelpScreen(ModalScreen[None]):
    """The help over the current screen; the E-stop still works here (a priority binding)."""

    DEFAULT_CSS = """
    HelpScreen { align: center middle; }
    #help-scroll { width: 78; max-width: 100%; height: 90%; border: round $accent; background: $surface; padding: 0 1; }
    """
    BINDINGS = [Binding("escape,question_mark,f1,q", "close", "Close help")]

    def __init__(self, text: Text) -> None:
        super().__init__()
        self.text = text

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="help-scroll"):
            yield Static(self.text, id="help-text")

    def action_close(self) -> None:
        self.dismiss()
