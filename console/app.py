"""The console app: wiring only. Views live in `console.views`, the runtime link in
`console.link`; every command runs in a link thread and comes back as a message.
The tabs are a plain ContentSwitcher under a one-line tab bar: switching is immediate
(TabbedContent could be left on the old tab when keys came fast in a real terminal)."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Iterable

from rich.text import Text
from textual import events, on
from textual.app import App, ComposeResult, SystemCommand
from textual.screen import Screen
from textual.binding import Binding
from textual.css.query import NoMatches
from textual.driver import Driver
from textual.scrollbar import ScrollBar, ScrollBarRender
from textual.widgets import ContentSwitcher, Footer, Input, OptionList

from console.collector import IdleCollector, freeze_startup_objects
from console.keys import INPUT_ACTIONS, QuitConfirm
from console.palette import palette_commands
from console.link import CommandOutcome, Link
from console.messages import CommandDone, DemoList, PredictionDone, StatusUpdate
from console.presence import OperatorPresence, SessionWatch
from console.views.demo import DemoView
from console.views.health import HealthView
from console.views.help import HelpScreen, help_text
from console.views.presets import PresetEntry, PresetLoader, PresetsView
from console.views.run import RunView, state_line
from console.views.start import StartDialog
from console.views.tune import TuneView
from console.status import disconnected, parse_status
from console.terminal import LOCALE_HINT, ascii_only, launch_environ, monochrome, utf8_locale
from console.widgets.ascii import AsciiScrollBarRender
from console.widgets.banner import Banner
from console.widgets.line import Line
from runtime.config.load import read_checked_experiment
from runtime.errors import IpcError

ESTOP_KEY = "ctrl+e"
"""E-stop: a control key passes unchanged through SSH, tmux and screen (their prefixes
are ctrl+b and ctrl+a), works with an input focused, and is far from q and s."""


LOG_LINES = 100
"""Event log lines kept (console and runtime, with their times)."""


def new_lines(before: tuple[str, ...], now: tuple[str, ...]) -> tuple[str, ...]:
    """The lines of `now`, a sliding tail of a log, that were not in `before`'s tail."""
    for overlap in range(min(len(before), len(now)), 0, -1):
        if before[-overlap:] == now[:overlap]:
            return now[overlap:]
    return now


TABS = {"presets": "1 Presets", "run": "2 Run", "tune": "3 Tune", "health": "4 Health", "demo": "5 Demo"}
"""The tabs, their keys and titles."""


def tab_bar(active: str) -> str:
    """The tab titles with the active one highlighted (Rich markup)."""
    return "  ".join(f"[reverse b] {title} [/]" if name == active else f" {title} " for name, title in TABS.items())


class ConsoleApp(App[None]):
    """The operator console, attached to the runtime at `socket_path`.

    Args:
        socket_path: the runtime's command socket.
        presets_folder: where to browse presets (`presets_dir()` when None).
        load_preset: reads and checks a preset for the browser (`motionbench console` hands in
            runtime.presets.load_preset; by default config's checks only).
        save_dir: where runs are recorded (.rrd, written by the runtime); None: not saved.
        start_overrides: `--set` values applied to every start (path -> value).
        link: False to draw without a runtime (the link is started by default).
    """

    CSS_PATH = "app.tcss"
    TITLE = "motionbench"
    ENABLE_COMMAND_PALETTE = True  # every action by name (ctrl+p); its hint is in the help, not the footer
    BINDINGS = [
        Binding(ESTOP_KEY, "estop", "E-STOP", priority=True),
        Binding("1", "tab('presets')", "Presets", show=False),  # the tab titles show 1-4
        Binding("2", "tab('run')", "Run", show=False),
        Binding("3", "tab('tune')", "Tune", show=False),
        Binding("4", "tab('health')", "Health", show=False),
        Binding("5", "tab('demo')", "Demo", show=False),
        Binding("s", "start", "Start"),
        Binding("x", "stop", "Stop"),
        Binding("a", "abort", "Abort"),
        Binding("R", "reset", "Reset"),
        Binding("p", "plots", "Plots"),
        Binding("v", "viewer", "Viewer"),
        Binding("V", "disconnect_viewer", "Viewer off", show=False),
        Binding("q", "quit", "Quit"),
        Binding("escape", "leave_input", "Leave input", show=False),
        # a priority binding acts as the key is read, before the keys after it go to the
        # field that had focus: Tab then text in one read (a slow SSH link) lands in the next field
        Binding("tab", "focus_next", "Next field", show=False, priority=True),
        Binding("shift+tab", "focus_previous", "Previous field", show=False, priority=True),
        Binding("question_mark,f1", "help", "Help"),
    ]

    def __init__(self, socket_path: Path, presets_folder: Path | None = None, save_dir: Path | None = None,
                 start_overrides: dict[str, Any] | None = None, link: bool = True,
                 load_preset: PresetLoader = read_checked_experiment, demo: str | None = None,
                 demo_rounds: int | None = None) -> None:
        super().__init__()
        self.socket_path = Path(socket_path)
        self.presets_folder = presets_folder
        self.load_preset = load_preset
        self.save_dir = save_dir
        self.start_overrides = dict(start_overrides or {})
        self.view = disconnected("connecting...")
        self.console_log: list[str] = []
        self.quit_confirm = QuitConfirm()
        self.presence: OperatorPresence | None = None  # set on a real terminal (console.driver)
        self._withheld: str | None = None
        self.viewer_next: tuple[str | None] | None = None  # (URL,) to forward the next run to (v while idle)
        self.collector = IdleCollector()
        self.link = Link(self.socket_path, self._on_status) if link else None
        self.demo_on_start = (demo, demo_rounds)  # `motionbench demo NAME`: played once attached
        self.ascii_only = ascii_only(launch_environ())  # no UTF-8 locale, or a vt100: plots and borders in ASCII

    def get_driver_class(self) -> type[Driver]:
        """Textual's driver; on Linux the one that takes the terminal's presence answers."""
        driver = super().get_driver_class()
        if os.name != "posix":  # Textual's Windows driver: no presence round trip there
            return driver
        from textual.drivers.linux_driver import LinuxDriver  # needs termios: imported here only

        if driver is LinuxDriver:
            from console.driver import PresenceDriver

            return PresenceDriver
        return driver

    def compose(self) -> ComposeResult:
        yield Line(id="statebar")
        yield Banner(id="banner")
        yield Line(tab_bar("presets"), id="tabbar")
        with ContentSwitcher(initial="presets-view", id="tabs"):
            yield PresetsView(self.presets_folder, self.load_preset)
            yield RunView()
            yield TuneView()
            yield HealthView()
            yield DemoView()
        yield Footer(show_command_palette=False)

    @property
    def active_tab(self) -> str:
        """The tab on screen: presets, run, tune or health."""
        return (self.query_one(ContentSwitcher).current or "presets-view").removesuffix("-view")

    def on_mount(self) -> None:
        if monochrome(os.environ, self.no_color):
            self.add_class("-mono")  # the banner as black on white: grey on grey is unreadable
        if self.ascii_only:
            self.add_class("-ascii")  # ASCII borders, no block-drawn progress bar (app.tcss)
            ScrollBar.renderer = AsciiScrollBarRender  # Textual's own has no setting for its glyphs
            if not utf8_locale(launch_environ()):
                self.say(LOCALE_HINT, error=True)
        self._draw_statebar()
        self._start_presence()
        if self.link is not None:
            self.link.start()
            name, rounds = self.demo_on_start
            if name is not None:
                self._demo_action("start", name, rounds)
                self.action_tab("demo")
        self.call_after_refresh(freeze_startup_objects)

    def _start_presence(self) -> None:
        """On a real terminal, heartbeats go out only while it answers (console.presence);
        a headless test driver has no terminal to ask, and heartbeats unconditionally."""
        attach = getattr(self._driver, "attach_round_trip", None)
        if attach is None or self.link is None:
            return
        self.presence = OperatorPresence(attach(), SessionWatch(os.environ))
        self.presence.start()
        self.link.presence = self.presence.absence

    def on_unmount(self) -> None:
        ScrollBar.renderer = ScrollBarRender  # a class setting: the next app in this process draws its own
        if self.presence is not None:
            self.presence.stop()
        if self.link is not None:
            self.link.close()

    # -- status ------------------------------------------------------------------------

    def _on_status(self, reply: dict[str, Any] | IpcError) -> None:
        """In the link's status thread: parse, then hand over to the app's loop."""
        view = disconnected(str(reply)) if isinstance(reply, IpcError) else parse_status(reply)
        self.post_message(StatusUpdate(view))

    def on_status_update(self, message: StatusUpdate) -> None:
        self._log_runtime_lines(self.view.log, message.view.log)
        self.view = message.view
        if self.presence is not None:
            self.presence.detach_policy = self.view.on_console_detach
        self.collector.tick(bench_moving=self.view.state in ("running", "stopping") or self.view.torque_on)
        try:
            self._note_withheld()  # it may say so on the run view: drawing too
            self._draw_statebar()
            self.query_one(Banner).show(self.view)
            self._draw_tab(self.active_tab)
        except NoMatches:  # a status that arrived while the app is closing: nothing to draw on
            pass

    def _log_runtime_lines(self, before: tuple[str, ...], now: tuple[str, ...]) -> None:
        """The runtime's new log lines into the event log, stamped when they arrived (the
        runtime keeps a sliding tail of them, with no wall-clock time)."""
        for line in new_lines(before, now):
            self.console_log.append(f"{time.strftime('%H:%M:%S')} runtime: {line}")
        del self.console_log[:-LOG_LINES]

    def _note_withheld(self) -> None:
        """Log when the heartbeat is held back for an absent operator, and when it resumes."""
        if self.link is not None and self.link.starved:
            self.say(self.link.starved, error=True)
            self.link.starved = None
        withheld = self.link.withheld if self.link is not None else None
        # once per episode: the reason's text counts up ("for 5.57 s", "5.61 s") while the
        # answers queued behind a frozen link come in, and each was a toast of its own
        if (withheld is None) != (self._withheld is None) and not self._presence_starting():
            self._withheld = withheld
            self.say(f"heartbeat withheld: {withheld}" if withheld else "operator present: heartbeat resumed",
                     error=withheld is not None)

    def _presence_starting(self) -> bool:
        """The terminal's first answer is on its way: no withheld heartbeat to report yet."""
        trip = self.presence.round_trip if self.presence is not None else None
        return trip is not None and trip.answered_at is None

    def _draw_tab(self, tab: str, switched: bool = False) -> None:
        """Redraw only what is on screen (the console stays light); the plots' history
        is kept whatever the tab, so the run view is complete when it comes back.
        `switched`: the tab has just come on screen, so everything on it is drawn anew."""
        run_view = self.query_one(RunView)
        if tab == "run":
            run_view.update_view(self.view, redraw=switched)
        else:
            run_view.keep(self.view)
        if tab == "tune":
            self.query_one(TuneView).update_view(self.view)
        elif tab == "health":
            self.query_one(HealthView).update_view(self.view, self.console_log)
        elif tab == "demo":
            self.query_one(DemoView).update_view(self.view)

    def _draw_statebar(self) -> None:
        self.query_one("#statebar", Line).show(Text.assemble((" ^E E-STOP ", "b white on red"), " ",
                                                             state_line(self.view)))

    # -- commands ----------------------------------------------------------------------

    def send(self, cmd: str, ok_text: str, **args: Any) -> None:
        """Send one command in the background; its outcome comes back as CommandDone.

        Args:
            ok_text: the line shown on success, formatted with the args and the result.
        """
        if self.link is None:
            self.say(f"{cmd}: no runtime link", error=True)
            return
        self.link.submit(cmd, args, lambda outcome: self._done(outcome, ok_text))

    def _done(self, outcome: CommandOutcome, ok_text: str) -> None:
        """In a link thread: turn the outcome into a message for the app's loop."""
        if outcome.ok:
            text = ok_text.format_map({**outcome.args, **(outcome.result or {})})
        else:
            text = outcome.error or ""
        self.post_message(CommandDone(outcome.cmd, outcome.ok, text))

    def on_command_done(self, message: CommandDone) -> None:
        self.say(message.text, error=not message.ok)
        if message.cmd == "start" and isinstance(self.screen, StartDialog):
            if message.ok:
                self.screen.dismiss()
            else:  # the runtime's words, in the dialog, still open to correct the value
                self.screen.refused(message.text)
        if message.cmd == "start" and message.ok and self.viewer_next is not None:
            self._send_connect_viewer(self.viewer_next[0])  # the URL noted while nothing ran
            self.viewer_next = None
        if message.cmd == "start" and message.ok:
            self.action_tab("run")  # once started: switching at the key press could race a tab switch in flight
        if message.cmd == "set":
            self.query_one(TuneView).message(("[b green]" if message.ok else "[b red]") + message.text + "[/]")

    def say(self, text: str, error: bool = False) -> None:
        self.console_log.append(f"{time.strftime('%H:%M:%S')} {text}")
        del self.console_log[:-LOG_LINES]
        self.query_one(RunView).message(("[b red]" if error else "[green]") + text.replace("[", r"\[") + "[/]")
        if error:
            self.notify(text, severity="error", timeout=6)

    # -- actions -----------------------------------------------------------------------

    async def on_event(self, event: events.Event) -> None:
        if isinstance(event, events.Key) and not event.is_forwarded and event.key != "q":
            self.quit_confirm.disarm()  # q, then anything else: the next q asks again
        await super().on_event(event)

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        """While an input has focus only the E-stop and Escape act (console.keys)."""
        return action in INPUT_ACTIONS or not isinstance(self.focused, Input)

    def action_help(self) -> None:
        if not isinstance(self.screen, HelpScreen):
            self.push_screen(HelpScreen(help_text(self.BINDINGS, {"5 Demo": DemoView.BINDINGS})))

    def get_system_commands(self, screen: Screen[Any]) -> Iterable[SystemCommand]:
        """The command palette: Textual's own commands and every action of the console."""
        yield from super().get_system_commands(screen)
        for command in palette_commands(self):
            yield command

    def action_leave_input(self) -> None:
        if isinstance(self.focused, Input):
            if self.focused.id == "tune-input":
                self.query_one(TuneView).end_edit()
            else:
                self.set_focus(None)

    async def action_quit(self) -> None:
        """Quit the console; the runtime stays. During a run, ask for a second q right
        after the first: the run then ends by the rig's on_console_loss policy."""
        if self.view.state in ("running", "stopping") and not self.quit_confirm.press():
            self.say("a run is in progress: without a console the runtime applies its on_console_loss "
                     "policy (safe stop); press q again to quit", error=True)
            return
        self.exit()

    def action_estop(self) -> None:
        self.send("estop", "E-STOP sent: the runtime brakes to a safe stop, then torque off",
                  reason="console E-stop key")

    def action_reset(self) -> None:
        self.send("reset", "reset: latch cleared, bench idle")

    def action_start(self) -> None:
        """Start the selected preset with the console's overrides (`s`: no questions)."""
        entry = self._startable()
        if entry is not None:
            self._send_start(entry, self.start_overrides)

    def _startable(self) -> PresetEntry | None:
        """The selected preset if it may start from here, else None (and why, on screen)."""
        entry = self.query_one(PresetsView).selected
        if entry is None:
            self.say("no preset selected (1: Presets)", error=True)
            return None
        if not entry.valid:
            self.say(f"{entry.name} has errors and cannot start: {entry.problems[0]}", error=True)
            return None
        if self.link is not None and self.link.withheld:  # a run nobody watches: not from this console
            self.say(f"not started: the operator counts as absent ({self.link.withheld})", error=True)
            return None
        return entry

    def _send_start(self, entry: PresetEntry, overrides: dict[str, Any]) -> None:
        save = None
        if self.save_dir is not None:
            save = str((self.save_dir / f"{entry.name}-{time.strftime('%Y%m%d-%H%M%S')}.rrd").resolve())
        self.query_one(RunView).history.clear()
        done = "started {preset}"
        if entry.rig and self.view.rig and entry.rig != self.view.rig:  # the runtime's rig runs it, not the preset's
            done += f" on {self.view.rig}, this runtime's rig (the preset names {entry.rig})"
        self.send("start", done, preset=str(entry.path), set=overrides, save=save)

    @on(OptionList.OptionSelected, "#preset-list")
    def _open_start_dialog(self, event: OptionList.OptionSelected) -> None:
        """Enter on a preset: the start dialog, its defaults filled in."""
        entry = self._startable()
        if entry is not None and not isinstance(self.screen, StartDialog):
            self.push_screen(StartDialog(entry, self.start_overrides))

    @on(StartDialog.Start)
    def _start_from_dialog(self, message: StartDialog.Start) -> None:
        self._send_start(message.entry, message.overrides)

    def action_stop(self) -> None:
        self.send("stop", "stop: braking to standstill")

    def action_abort(self) -> None:
        self.send("abort", "abort: torque off at once")

    def action_plots(self) -> None:
        self.say(f"plots: {self.query_one(RunView).next_plot_set()}")

    def action_viewer(self) -> None:
        field = self.query_one("#viewer-url", Input)
        self.action_tab("health")
        field.focus()
        if self._nothing_to_forward():
            self.say("nothing is being recorded now: Enter keeps this URL, and the next run started "
                     "here is forwarded to that viewer")

    def _nothing_to_forward(self) -> bool:
        """No run in progress: the runtime forwards only a run's recording, so a viewer
        connected now would receive nothing (the runtime refuses it)."""
        return not self.view.connected or self.view.run_ended

    @on(Input.Submitted, "#viewer-url")
    def _connect_viewer(self, event: Input.Submitted) -> None:
        url = self.query_one(HealthView).viewer_url
        if self._nothing_to_forward():
            self.viewer_next = (url,)
            self.say(f"the next run started here is forwarded to {url or 'the local viewer'}")
        else:
            self._send_connect_viewer(url)
        # the field keeps the focus: keys typed on after Enter stay text (Escape leaves it)

    def _send_connect_viewer(self, url: str | None) -> None:
        self.send("connect_viewer", "forwarding to the viewer at {url}", url=url)

    def action_disconnect_viewer(self) -> None:
        self.send("disconnect_viewer", "viewer forwarding stopped")

    def action_tab(self, tab: str) -> None:
        self.query_one(ContentSwitcher).current = f"{tab}-view"
        self.query_one("#tabbar", Line).show(tab_bar(tab))
        self._draw_tab(tab, switched=True)
        if tab == "demo" and self.link is not None:
            self.link.submit("demos", {}, lambda outcome: self.post_message(DemoList(outcome.result or {})))
        focus = {"presets": "#preset-list", "tune": "#tune-table", "demo": "#demo-list"}.get(tab)
        self.set_focus(self.query_one(focus) if focus else None)

    @on(DemoView.Act)
    def _on_demo_act(self, message: DemoView.Act) -> None:
        self._demo_action(message.action, message.name)

    def _demo_action(self, action: str, name: str | None = None, rounds: int | None = None) -> None:
        args: dict[str, Any] = {"action": action, "name": name}
        if action == "start":
            args["save_dir"] = str(self.save_dir.resolve()) if self.save_dir is not None else None
            args["rounds"] = rounds
        words = {"start": "demo {name} playing", "pause": "demo paused after this run", "resume": "demo resumed",
                 "skip": "demo: on to the next step", "stop": "demo ended: the run brakes to standstill"}
        self.send("demo", words[action], **{k: v for k, v in args.items() if v is not None})

    def on_demo_list(self, message: DemoList) -> None:
        self.query_one(DemoView).show_list(list(message.result.get("demos") or []))

    @on(TuneView.Apply)
    def _apply_tuning(self, message: TuneView.Apply) -> None:
        self.send("set", "{path} = {value:g} applied at cycle {cycle}", path=message.path, value=message.value)

    @on(TuneView.Predict)
    def _predict_tuning(self, message: TuneView.Predict) -> None:
        """The model's prediction for a typed value, computed by the runtime (off this thread)."""
        path, value = message.path, message.value
        if self.link is None:
            self.query_one(TuneView).show_prediction(path, value, None, "no runtime link")
            return
        self.link.submit("analyze", {"path": path, "value": value}, lambda outcome: self.post_message(
            PredictionDone(path, value, outcome.result if outcome.ok else None, outcome.error)))

    def on_prediction_done(self, message: PredictionDone) -> None:
        self.query_one(TuneView).show_prediction(message.path, message.value, message.result, message.error)
