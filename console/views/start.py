"""The start dialog: a preset's duration, its tunable parameters and any other override,
with the defaults filled in, checked by the runtime before anything moves.

Enter on a preset opens it; Enter in any field starts; Escape cancels. The dialog stays
open until the runtime has answered: a refusal (the runtime's own words, naming the field
and what is allowed) is shown in it, so the operator corrects the value and starts again."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.message import Message
from textual.screen import ModalScreen
from textual.widgets import Input, Static

from console.widgets.field import Field

from console.views.presets import PresetEntry

EXTRA_FIELD = "start-extra"
"""The free field for any other override: `path=value; path=value` (as `--set`)."""


def field_id(path: str) -> str:
    """A widget id for an override path (ids take no dots)."""
    return "start-" + path.replace(".", "--")


def start_fields(entry: PresetEntry, overrides: dict[str, Any]) -> list[tuple[str, str]]:
    """(path, text filled in) for the dialog: duration_s, then every tunable parameter,
    the console's `--set` values winning over the preset's own."""
    fields = [("duration_s", _text(overrides.get("duration_s", entry.duration_s)))]
    for path, value in entry.start_values:
        fields.append((path, _text(overrides.get(path, value))))
    return fields


def _text(value: Any) -> str:
    return f"{value:g}" if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)


def parse_extra(text: str) -> dict[str, str]:
    """`path=value; path=value` into overrides.

    Raises:
        ValueError: an item without `=` or with an empty path, in words.
    """
    out: dict[str, str] = {}
    for item in (part.strip() for part in text.replace(",", ";").split(";")):
        if not item:
            continue
        path, sep, value = item.partition("=")
        if not sep or not path.strip():
            raise ValueError(f"other overrides: {item!r} is not path=value (e.g. reference.step_rad_s=20)")
        out[path.strip()] = value.strip()
    return out


class StartDialog(ModalScreen[None]):
    """Overrides for one start of `entry`; posts `StartDialog.Start` on Enter.

    Args:
        entry: the preset to start (a valid one).
        overrides: the console's `--set` values, filled in where they apply.
    """

    DEFAULT_CSS = """
    StartDialog { align: center middle; }
    #start-box { width: 76; max-width: 100%; height: auto; max-height: 90%; border: round $accent;
                 background: $surface; padding: 0 1; }
    #start-box Static { height: auto; }
    #start-box Input { width: 100%; }
    #start-error { color: $error; text-style: bold; }
    """
    BINDINGS = [Binding("escape", "cancel", "Cancel the start")]

    @dataclass
    class Start(Message):
        """Start the preset with these overrides (path -> text, as typed)."""

        entry: PresetEntry
        overrides: dict[str, Any]

    def __init__(self, entry: PresetEntry, overrides: dict[str, Any]) -> None:
        super().__init__()
        self.entry = entry
        self.fields = start_fields(entry, overrides)
        self.extra = {k: v for k, v in overrides.items() if k not in dict(self.fields)}

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="start-box"):
            yield Static(f"[b]start {self.entry.name}[/b]  Tab: next field, Enter starts, Esc cancels", id="start-title")
            for path, text in self.fields:
                yield Static(path)
                yield Field(text, id=field_id(path))
            yield Static("other overrides (path=value; path=value)")
            yield Field("; ".join(f"{k}={v}" for k, v in self.extra.items()), id=EXTRA_FIELD)
            yield Static("", id="start-error")

    def on_mount(self) -> None:
        self.query_one(f"#{field_id('duration_s')}", Input).focus()

    def overrides(self) -> dict[str, Any]:
        """What the fields say, as overrides for the runtime (it checks them all)."""
        out: dict[str, Any] = {}
        for path, _ in self.fields:
            out[path] = self.query_one(f"#{field_id(path)}", Input).value.strip()
        out.update(parse_extra(self.query_one(f"#{EXTRA_FIELD}", Input).value))
        return out

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        try:
            overrides = self.overrides()
        except ValueError as exc:
            self.refused(str(exc))
            return
        self.query_one("#start-error", Static).update("starting...")
        self.post_message(self.Start(self.entry, overrides))

    def refused(self, why: str) -> None:
        """The runtime refused the start: its reason, the dialog still open to correct it."""
        self.query_one("#start-error", Static).update("not started: " + why.replace("[", r"\["))

    def action_cancel(self) -> None:
        self.dismiss()
