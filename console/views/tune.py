"""Tuning panel: the running preset's tunable parameters, value and bounds; an edit
is checked here (`console.tuning`) and again by the runtime, whose refusal is shown.

While a value is typed, the model's prediction for it (margins, Ms, flexible-mode damping)
is shown beside the current loop's: the runtime computes it (`analyze`, off this thread);
a value the model predicts unstable is applied only on a second Enter. A value submitted
before its prediction has arrived waits for it (the E-stop never does: it has its own key
and connection)."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.message import Message
from textual.widgets import DataTable, Input, Static

from console.prediction import prediction_text
from console.widgets.field import Field
from console.status import StatusView, Tunable
from console.tuning import TuneRefused, check_value

PREDICT_AFTER_S = 0.3
"""Typing pause after which the typed value's prediction is asked for."""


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

    class Predict(Message):
        """Ask the runtime what the model predicts with `path` = `value` (the app sends it)."""

        def __init__(self, path: str, value: float) -> None:
            super().__init__()
            self.path, self.value = path, value

    def __init__(self) -> None:
        super().__init__(id="tune-view")
        self.tunables: tuple[Tunable, ...] = ()
        self.period_s: float | None = None  # the runtime's loop period, from the status
        # (path, value) -> the runtime's analyze reply, or {"error": why}; for the values now
        self.predictions: dict[tuple[str, float], dict] = {}
        # one analysis in flight at a time, and only the latest typed value waits behind it
        self._in_flight: tuple[str, float] | None = None
        self._next: tuple[str, float] | None = None
        self._waiting: tuple[str, float] | None = None  # submitted, applied once predicted
        self._confirming: tuple[str, float] | None = None  # predicted unstable: a second Enter applies
        self._timer = None

    def compose(self) -> ComposeResult:
        yield Static("", id="tune-title")
        yield DataTable(id="tune-table", cursor_type="row", zebra_stripes=True)
        yield Static("Enter: edit the highlighted parameter; Enter again applies, Esc cancels", id="tune-help")
        yield Field(placeholder="new value", id="tune-input", disabled=True)
        yield Static("", id="tune-message")
        prediction = Static("", id="tune-prediction")
        prediction.display = False  # takes no line until there is a prediction to show
        yield prediction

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
            self.predictions.clear()  # they were made beside the loop's earlier values
            self._prediction("")  # and so was the one on screen: its "now" is no longer now
            self._in_flight = None  # a reply still on its way is kept when it comes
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
        self._waiting = self._confirming = None
        self._prediction("")
        self.query_one(DataTable).focus()

    # -- the prediction of a typed value ------------------------------------------------

    def on_input_changed(self, event: Input.Changed) -> None:
        event.stop()
        tunable = self.highlighted
        if event.input.disabled or tunable is None:
            return
        if self._timer is not None:
            self._timer.stop()
        try:
            value = check_value(event.value, tunable, self.period_s)
        except TuneRefused:
            self._prediction("")
            return
        key = (tunable.path, value)
        if value == tunable.value:  # the loop as it is: nothing to compare
            self._prediction("")
        elif key in self.predictions:
            self._show(key)
        else:
            self._timer = self.set_timer(PREDICT_AFTER_S, lambda: self._ask(key))

    def _ask(self, key: tuple[str, float]) -> None:
        if key in self.predictions:
            return
        self._prediction(f"model prediction for {key[0]} = {key[1]:g}: computing...")
        if self._in_flight is None:
            self._in_flight = key
            self.post_message(self.Predict(*key))
        elif self._in_flight != key:
            self._next = key  # replaces a value typed earlier that nobody waits for now

    def show_prediction(self, path: str, value: float, result: dict | None, error: str | None) -> None:
        """The runtime's answer to `Predict` (from the app): show it, and act on a value
        submitted while it was computed."""
        key = (path, value)
        self.predictions[key] = result if result is not None else {"error": error or "no reply"}
        if self._in_flight == key:
            self._in_flight = None
        if self._typed() == key:
            self._show(key)
        if self._waiting == key:
            self._waiting = None
            self._decide(key)
        following, self._next = self._next, None
        if following is not None:
            self._ask(following)

    def _typed(self) -> tuple[str, float] | None:
        tunable = self.highlighted
        field = self.query_one("#tune-input", Input)
        if tunable is None or field.disabled:
            return None
        try:
            return tunable.path, check_value(field.value, tunable, self.period_s)
        except TuneRefused:
            return None

    def _prediction(self, text: str) -> None:
        widget = self.query_one("#tune-prediction", Static)
        widget.update(text)
        widget.display = bool(text)

    def _show(self, key: tuple[str, float]) -> None:
        prediction = self.predictions[key]
        text = (f"model prediction: none ({prediction['error']})" if "error" in prediction
                else prediction_text(prediction))
        self._prediction(text)

    # -- applying ---------------------------------------------------------------------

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
        key = (tunable.path, value)
        if value == tunable.value:  # no change to the loop: nothing to predict
            self._apply(key)
        elif self._confirming == key:  # the second Enter on a value predicted unstable
            self._confirming = None
            self._apply(key, "[b red]against the model's prediction (unstable)[/]: ")
        elif key in self.predictions:
            self._decide(key)
        else:
            self._waiting = key
            if self._timer is not None:
                self._timer.stop()
            self._ask(key)
            self.message(f"{key[0]} = {value:g}: waiting for the model's prediction before applying; Esc cancels")

    def _decide(self, key: tuple[str, float]) -> None:
        """Apply a predicted value, unless the model predicts it unstable: then ask again."""
        if self.predictions[key].get("unstable"):
            self._confirming = key
            self.message(f"[b red]the model predicts {key[0]} = {key[1]:g} UNSTABLE[/] (a closed-loop pole "
                         "outside the unit circle): Enter again applies it anyway, Esc cancels")
            return
        self._apply(key)

    def _apply(self, key: tuple[str, float], prefix: str = "") -> None:
        self._confirming = None
        self.message(f"{prefix}applying {key[0]} = {key[1]:g}; Enter applies another value, Esc leaves")
        self.post_message(self.Apply(*key))

    def key_escape(self) -> None:
        self.end_edit()

    def message(self, text: str) -> None:
        self.query_one("#tune-message", Static).update(text)
