"""Demo: the playlists the runtime knows, and the one playing: its current step with the
caption and the time left, what comes next, and the keys that pause, skip and stop it.

The playlist runs in the runtime (runtime/demo), not here: the console only asks and
shows, so a console that leaves does not take the demo's safety with it."""

from __future__ import annotations

from typing import Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical, VerticalScroll
from textual.message import Message
from textual.widgets import OptionList, Static
from textual.widgets.option_list import Option

from console.status import StatusView

ACTIVE_STATES = ("waiting", "running", "resting", "paused")


class DemoView(Vertical):
    """The demo list (Enter plays the highlighted one) above the playing demo's panel."""

    BINDINGS = [
        Binding("space", "demo('pause')", "Pause/resume"),
        Binding("n", "demo('skip')", "Next step"),
        Binding("X", "demo('stop')", "End demo"),
    ]

    class Act(Message):
        """The operator asks the runtime's demo to `action` (start: the demo `name`)."""

        def __init__(self, action: str, name: str | None = None) -> None:
            super().__init__()
            self.action, self.name = action, name

    def __init__(self) -> None:
        super().__init__(id="demo-view")
        self.names: list[str] = []
        self.demo: dict[str, Any] | None = None

    def compose(self) -> ComposeResult:
        yield Static("[b]demos[/b]  Enter: play   space: pause/resume   n: next step   X: end the demo",
                     id="demo-help")
        yield OptionList(id="demo-list")
        with VerticalScroll(id="demo-scroll"):
            yield Static("no demo playing", id="demo-panel")

    def show_list(self, demos: list[dict[str, Any]]) -> None:
        """The runtime's answer to `demos`: name and description (or its problem) of each."""
        options = self.query_one(OptionList)
        options.clear_options()
        self.names = [str(d.get("name")) for d in demos]
        for d in demos:  # one line each: 80 columns hold the name and the start of the description
            line = f"{d.get('name')}  {d.get('description', '')}"
            options.add_option(Option(_esc(line if len(line) <= 72 else line[:71] + "~"), id=str(d.get("name"))))
        if self.names:
            options.highlighted = 0

    def update_view(self, view: StatusView) -> None:
        self.demo = view.demo
        self.query_one("#demo-panel", Static).update(demo_text(view))

    @property
    def playing(self) -> bool:
        return bool(self.demo) and self.demo.get("state") in ACTIVE_STATES and bool(self.demo.get("active", True))

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        event.stop()
        self.post_message(self.Act("start", event.option.id))

    def action_demo(self, action: str) -> None:
        if action == "pause" and self.demo and self.demo.get("state") == "paused":
            action = "resume"
        self.post_message(self.Act(action))


def demo_text(view: StatusView) -> str:
    """The playing (or last) demo: state, step with caption and time left, next, playlist."""
    demo = view.demo
    if not demo:
        return "no demo playing: pick one above and press Enter"
    current, nxt = demo.get("current") or {}, demo.get("next") or {}
    steps = demo.get("steps") or []
    state = str(demo.get("state", "?"))
    style = "b red" if state in ("tripped", "refused") else "b"
    lines = [f"[b]{_esc(demo.get('name'))}[/b]  [{style}]{state.upper()}[/]  round "
             f"{int(current.get('round', 0)) + 1} of {demo.get('repeat')}, {demo.get('runs_done', 0)} runs done"]
    if demo.get("reason"):
        lines.append(f"[{style}]{_esc(demo['reason'])}[/]")
    if current and state in ("resting", "paused") and int(demo.get("runs_done", 0)) > 0:
        lines.append(f"after step {int(current.get('step', 0)) + 1}/{len(steps)} {_esc(current.get('preset'))}: "
                     f"{_time_left(view, demo, current)}")
    elif current:
        lines.append(f"step {int(current.get('step', 0)) + 1}/{len(steps)} [b]{_esc(current.get('preset'))}[/b]  "
                     f"{_time_left(view, demo, current)}")
        if current.get("caption"):
            lines.append(f"  {_esc(current['caption'])}")
    lines.append(f"next: {_esc(nxt.get('preset'))}: {_esc(nxt.get('caption', ''))}" if nxt else "next: (end of the demo)")
    marker = int(current.get("step", -1)) if current else -1
    lines += [("> " if i == marker else "  ") + f"{i + 1}. {_esc(s.get('preset'))}" for i, s in enumerate(steps)]
    return "\n".join(lines)


def _time_left(view: StatusView, demo: dict[str, Any], current: dict[str, Any]) -> str:
    if demo.get("state") == "running":
        left = max(0.0, float(current.get("duration_s", 0.0)) - view.run_time_s)
        return f"running, {left:.1f} s left"
    if demo.get("state") == "resting":
        return f"resting, the next run starts in {float(demo.get('rest_left_s', 0.0)):.1f} s"
    if demo.get("state") == "paused":
        return "paused (space resumes)"
    return str(demo.get("state", ""))


def _esc(value: Any) -> str:
    return str(value if value is not None else "-").replace("[", r"\[")
