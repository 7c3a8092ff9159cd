"""Tuning panel: the running preset's tunable parameters, value and bounds; an edit
is checked here (`console.tuning`) and again by the runtime, whose refusal is shown."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.message import Message
from textual.widgets import DataTable, Input, Static

from console.status import StatusView, Tunable
from console.tuning import TuneRefused, check_value


UNITS = {"controller.velocity.kp": "N*m*s/rad", "controller.velocity.ki": "N*m/rad",
         "controller.velocity.kd": "N*m*s^2/rad", "controller.position.kp": "1/s", "controller.position.ki": "1/s^2"}
"""Units of the gains, whose names carry none (SI, as the preset schema reads them)."""


def unit_of(path: str) -> str:
    """The unit of a tunable parameter: a gain's from `UNITS`, else from its name's suffix."""
    if path in UNITS:
        return UNITS[path]
    for suffix, unit in (("_rad_s", "rad/s"), ("_rad", "rad"), ("_nm", "N*m"), ("_hz", "Hz"), ("_s", "s"),
                         ("_band", "share")):
        if path.endswith(suffix):
            return unit
    return "-"


class TuneView(Vertical):
    """Table of tunables; Enter edits the highlighted one in the input below."""

    class Apply(Message):
        """The operator asks to set `path` to `value` (already checked by the console)."""

        def __init__(self, path: str, value: float) -> None:
            super().__init__()
            self.path, self.value = path, value

    def __init__(self) -> None:
        super().__init__(id="tune-view")
        self.tunables: tuple[Tunable, ...] = ()
        self.period_s: float | None = None  # the runtime's loop period, from the status

    def compose(self) -> ComposeResult:
        yield Static("", id="tune-title")
        yield DataTable(id="tune-table", cursor_type="row", zebra_stripes=True)
        yield Static("Enter: edit the highlighted parameter; Enter again applies, Esc cancels", id="tune-help")
        yield Input(placeholder="new value", id="tune-input", disabled=True)
        yield Static("", id="tune-message")

    def on_mount(self) -> None:
        table = self.query_one(DataTable)
        table.add_columns("parameter", "value", "min", "max", "unit")

    def update_view(self, view: StatusView) -> None:
        title = f"tunable parameters of {view.preset}" if view.preset else "no run: start a preset (1, then s)"
        if view.preset and view.state != "running":
            title += f" ({view.state}: edits are refused until it runs)"
        self.query_one("#tune-title", Static).update(title)
        self.period_s = view.period_s
        if view.tunables != self.tunables:
            self.tunables = view.tunables
            self._fill()

    def _fill(self) -> None:
        table = self.query_one(DataTable)
        row = table.cursor_row
        table.clear()
        for t in self.tunables:
            value = "-" if t.value is None else f"{t.value:g}"
            table.add_row(t.path, value, f"{t.min:g}", f"{t.max:g}", unit_of(t.path), key=t.path)
        if self.tunables:
            table.move_cursor(row=min(row, len(self.tunables) - 1))

    @property
    def highlighted(self) -> Tunable | None:
        table = self.query_one(DataTable)
        if not self.tunables or table.cursor_row >= len(self.tunables):
            return None
        return self.tunables[table.cursor_row]

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        self.begin_edit()

    def begin_edit(self) -> None:
        tunable = self.highlighted
        if tunable is None:
            return
        field = self.query_one("#tune-input", Input)
        field.disabled = False
        field.value = "" if tunable.value is None else f"{tunable.value:g}"
        field.placeholder = f"{tunable.path} in [{tunable.min:g}, {tunable.max:g}] {unit_of(tunable.path)}"
        field.focus()

    def end_edit(self) -> None:
        field = self.query_one("#tune-input", Input)
        field.disabled = True
        self.query_one(DataTable).focus()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        tunable = self.highlighted
        if tunable is None:
            return
        try:
            value = check_value(event.value, tunable, self.period_s)
        except TuneRefused as exc:
            self.message(f"[b red]refused by the console:[/] {exc}; nothing changed")
            return
        # the input keeps the focus, its text selected: keys typed on after Enter (under
        # lag, or 'abc' meant for it) stay text here, never reach the table or a binding
        event.input.select_all()
        self.message(f"applying {tunable.path} = {value:g}; Enter applies another value, Esc leaves")
        self.post_message(self.Apply(tunable.path, value))

    def key_escape(self) -> None:
        self.end_edit()

    def message(self, text: str) -> None:
        self.query_one("#tune-message", Static).update(text)
