"""Interlocks and health: interlock states, first fault, loop timing, real-time mode,
backend status, where the recording goes, and the event log."""

from __future__ import annotations

from typing import Any

from textual.app import ComposeResult
from textual.containers import Vertical, VerticalScroll
from textual.widgets import Input, Static

from console.status import StatusView


def _us(value: Any) -> str:
    return f"{value:.1f} us" if isinstance(value, (int, float)) else "-"


def interlock_text(view: StatusView) -> str:
    """The interlocks the status carries (whatever they are), and the first fault."""
    if view.interlocks:
        rows = [f"  {i.name:<22} {i.state:<10} {i.detail}" for i in view.interlocks]
        lines = "\n".join(r.replace("[", r"\[") for r in rows)
    else:
        lines = "  (this runtime reports no per-interlock list; trips show below)"
    fault = view.first_fault.replace("[", r"\[") if view.first_fault else "none"
    style = "b red" if view.tripped else "b"
    return f"[b]interlocks[/b] state {view.state}\n{lines}\n[{style}]first fault:[/] {fault}"


def timing_text(view: StatusView) -> str:
    """Loop timing, real-time mode and backend status."""
    t, rt = view.timing, view.realtime
    window = t.get("window_cycles")
    timing = (f"lateness p50 {_us(t.get('lateness_p50_us'))}  p99 {_us(t.get('lateness_p99_us'))}"
              f"  max {_us(t.get('lateness_max_us'))}  overruns {t.get('overruns', '-')}"
              f"  (last {window} cycles of the run)" if window else "no run timing yet (start a run)")
    notes = "; ".join(str(n) for n in rt.get("notes", ())) or ""
    bus = view.signals.get("bus.ok")
    backend = ("loop alive" if view.loop_alive else "[b red]loop process DOWN[/]") + \
              (f", bus {'ok' if bus else 'NOT ok'}" if bus is not None else "") + \
              (f", fault: {view.fault}" if view.fault else "")
    return (f"[b]loop[/b] {timing}\n[b]real-time[/b] {rt.get('mode', '?')} {notes}\n"
            f"[b]backend[/b] rig {view.rig}: {backend}")


def recording_text(view: StatusView) -> str:
    save = view.save or "no file"
    viewer = view.viewer_url or "not forwarding to a viewer"
    return f"[b]recording[/b] {save}\n[b]viewer[/b] {viewer}   (v: connect to the URL below, V: disconnect)"


class HealthView(Vertical):
    """Everything about the bench's health on one screen."""

    def __init__(self) -> None:
        super().__init__(id="health-view")

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="health-scroll"):
            yield Static("", id="health-interlocks")
            yield Static("", id="health-timing")
            yield Static("", id="health-recording")
            yield Input(placeholder="viewer URL (empty: the local viewer)", id="viewer-url")
            yield Static("[b]event log[/b]", id="health-log-title")
            yield Static("", id="health-log")

    def update_view(self, view: StatusView, console_log: list[str]) -> None:
        if view.connected:
            self.query_one("#health-interlocks", Static).update(interlock_text(view))
            self.query_one("#health-timing", Static).update(timing_text(view))
            self.query_one("#health-recording", Static).update(recording_text(view))
        lines = [f"runtime: {line}" for line in view.log[-12:]] + [f"console: {line}" for line in console_log[-6:]]
        self.query_one("#health-log", Static).update("\n".join(lines).replace("[", r"\[") or "(empty)")

    @property
    def viewer_url(self) -> str | None:
        return self.query_one("#viewer-url", Input).value.strip() or None
