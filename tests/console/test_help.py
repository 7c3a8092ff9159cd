"""Help and conventions (issue 13.5): every key in the help, a Pilot test per key there,
the command palette with every action, Escape leaving any field, units on Tune bounds."""

from __future__ import annotations

from typing import Callable

import pytest
from textual.command import CommandPalette
from textual.widgets import Input

from console.app import ConsoleApp, new_lines
from console.palette import COMMANDS
from console.views.demo import DemoView
from console.messages import StatusUpdate
from console.views.help import SCREEN_KEYS, HelpScreen, help_text, key_name
from console.views.start import StartDialog
from console.status import parse_status
from console.views.tune import unit_of
from tests.console.pilot import logged


def help_words() -> str:
    return help_text(ConsoleApp.BINDINGS, {"5 Demo": DemoView.BINDINGS}).plain


def test_every_binding_is_in_the_help_with_its_description() -> None:
    words = help_words()
    for binding in ConsoleApp.BINDINGS + DemoView.BINDINGS:
        assert f"{key_name(binding):<12} {binding.description}" in words, binding


def test_the_palette_has_every_action_of_a_binding() -> None:
    # Escape and Tab: keys of a field, not commands
    bound = {b.action for b in ConsoleApp.BINDINGS} - {"leave_input", "focus_next", "focus_previous"}
    assert {action for _, _, action in COMMANDS} == bound


def sent(cmd: str) -> Callable[[ConsoleApp], bool]:
    return lambda app: logged(app, f"{cmd}: no runtime link")


KEY_EFFECTS: dict[str, Callable[[ConsoleApp], bool]] = {
    "ctrl+e": sent("estop"), "s": sent("start"), "x": sent("stop"), "a": sent("abort"), "R": sent("reset"),
    "V": sent("disconnect_viewer"), "p": lambda app: logged(app, "plots: position"),
    "1": lambda app: app.active_tab == "presets", "2": lambda app: app.active_tab == "run",
    "3": lambda app: app.active_tab == "tune", "4": lambda app: app.active_tab == "health",
    "5": lambda app: app.active_tab == "demo",
    "v": lambda app: app.active_tab == "health" and app.focused is app.query_one("#viewer-url"),
    "question_mark": lambda app: isinstance(app.screen, HelpScreen),
    "f1": lambda app: isinstance(app.screen, HelpScreen),
    "ctrl+p": lambda app: isinstance(app.screen, CommandPalette),
    "q": lambda app: app._exit,
    "tab": lambda app: app.focused is app.query_one("#preset-detail-scroll"),  # from the preset list
    "shift+tab": lambda app: app.focused is app.query_one("#preset-detail-scroll"),  # around, backwards
}
"""What each key of the help does, seen on a console with no runtime (commands say so)."""


def test_every_key_of_the_app_has_a_pilot_test() -> None:
    keys = {k.strip() for b in ConsoleApp.BINDINGS for k in b.key.split(",")} - {"escape"}  # escape: below
    assert keys | {"ctrl+p"} == set(KEY_EFFECTS)


@pytest.mark.parametrize("key", list(KEY_EFFECTS))
async def test_each_key_does_what_the_help_says(key: str) -> None:
    app = ConsoleApp("/nonexistent.sock", link=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("2" if key == "p" else "1")
        await pilot.press(key)
        await pilot.pause()
        assert KEY_EFFECTS[key](app), (key, app.console_log, app.screen, app.focused)


@pytest.mark.parametrize("key", ["space", "n", "X"])
async def test_the_demo_keys(key: str) -> None:
    app = ConsoleApp("/nonexistent.sock", link=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("5", key)
        await pilot.pause()
        assert logged(app, "demo: no runtime link")


async def test_escape_leaves_the_viewer_field_and_the_help() -> None:
    app = ConsoleApp("/nonexistent.sock", link=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("v")
        assert isinstance(app.focused, Input)
        await pilot.press("s", "escape")  # s is text there; Escape leaves the field
        assert app.query_one("#viewer-url", Input).value == "s" and app.focused is None
        await pilot.press("question_mark")
        assert isinstance(app.screen, HelpScreen)
        await pilot.press("escape")
        assert not isinstance(app.screen, HelpScreen)


async def test_v_with_nothing_to_forward_says_so_and_keeps_the_url() -> None:
    app = ConsoleApp("/nonexistent.sock", link=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("v")
        assert logged(app, "nothing is being recorded now: Enter keeps this URL")
        await pilot.press(*"rerun+http://127.0.0.1:9/proxy", "enter")
        assert app.viewer_next == ("rerun+http://127.0.0.1:9/proxy",)
        assert logged(app, "the next run started here is forwarded to rerun+http://127.0.0.1:9/proxy")
        assert not logged(app, "connect_viewer: no runtime link")  # nothing sent: nothing to forward yet


async def test_the_palette_runs_an_action() -> None:
    app = ConsoleApp("/nonexistent.sock", link=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("ctrl+p")
        await pilot.press(*"Tab: Health")
        await pilot.pause(0.5)
        await pilot.press("enter")
        await pilot.pause(0.3)
        assert app.active_tab == "health"


TUNABLES = {"tunable": {"controller.velocity.kp": {"min": 0.0, "max": 0.2, "value": 0.04},
                        "controller.velocity.ki": {"min": 0.0, "max": 2.0, "value": 0.3}}}
"""A runtime's status with two tunables, for the Tune tab's keys."""


async def presets_up_down(pilot, app: ConsoleApp) -> None:
    browser = app.query_one("PresetsView")
    await pilot.press("home", "down")
    second = browser.selected
    await pilot.press("up")
    assert browser.selected is browser.entries[0] and second is browser.entries[1]
    assert browser.entries[0].name in str(app.query_one("#preset-detail").render())


async def presets_enter(pilot, app: ConsoleApp) -> None:
    await pilot.press("enter")
    assert isinstance(app.screen, StartDialog)


async def run_stop_abort(pilot, app: ConsoleApp) -> None:
    await pilot.press("x", "a")
    assert logged(app, "stop: no runtime link") and logged(app, "abort: no runtime link")


async def tune_up_down(pilot, app: ConsoleApp) -> None:
    table = app.query_one("#tune-table")
    await pilot.press("down")
    assert table.cursor_row == 1
    await pilot.press("up")
    assert table.cursor_row == 0


async def tune_enter(pilot, app: ConsoleApp) -> None:
    await pilot.press("down", "enter")
    field = app.query_one("#tune-input", Input)
    assert app.focused is field and field.value == "0.3"
    await pilot.press(*["backspace"] * 5, *"0.5", "enter")
    assert logged(app, "set: no runtime link")  # a value within bounds goes to the runtime


async def tune_escape(pilot, app: ConsoleApp) -> None:
    await pilot.press("enter", "9", "escape")
    assert app.focused is app.query_one("#tune-table") and app.query_one("#tune-input", Input).disabled
    assert not logged(app, "set: no runtime link")


async def health_v(pilot, app: ConsoleApp) -> None:
    await pilot.press("v")
    assert app.focused is app.query_one("#viewer-url")


async def health_shift_v(pilot, app: ConsoleApp) -> None:
    await pilot.press("V")
    assert logged(app, "disconnect_viewer: no runtime link")


async def health_escape(pilot, app: ConsoleApp) -> None:
    await pilot.press("v", "x", "escape")
    assert app.focused is None and not logged(app, "stop: no runtime link")  # x was text in the field


async def demo_up_down(pilot, app: ConsoleApp) -> None:
    options = app.query_one("#demo-list")
    await pilot.press("down")
    assert options.highlighted == 1
    await pilot.press("up")
    assert options.highlighted == 0


async def demo_enter(pilot, app: ConsoleApp) -> None:
    await pilot.press("enter")
    assert logged(app, "demo: no runtime link")


async def presets_s(pilot, app: ConsoleApp) -> None:
    await pilot.press("s")
    assert logged(app, "start: no runtime link")


async def run_p(pilot, app: ConsoleApp) -> None:
    await pilot.press("p")
    assert logged(app, "plots: position")


SCREEN_KEY_EFFECTS = {
    ("1 Presets", "up/down"): presets_up_down, ("1 Presets", "s"): presets_s,
    ("1 Presets", "Enter"): presets_enter,
    ("2 Run", "p"): run_p, ("2 Run", "x / a"): run_stop_abort,
    ("3 Tune", "up/down"): tune_up_down, ("3 Tune", "Enter"): tune_enter, ("3 Tune", "Esc"): tune_escape,
    ("4 Health", "v"): health_v, ("4 Health", "V"): health_shift_v, ("4 Health", "Esc"): health_escape,
    ("5 Demo", "up/down"): demo_up_down, ("5 Demo", "Enter"): demo_enter,
}
"""A Pilot check of every key the help lists per screen, on a console with no runtime."""


def test_every_key_the_help_lists_per_screen_has_a_pilot_test() -> None:
    assert set(SCREEN_KEY_EFFECTS) == {(screen, key) for screen, keys in SCREEN_KEYS.items() for key, _ in keys}


@pytest.mark.parametrize("screen, key", list(SCREEN_KEY_EFFECTS), ids=lambda v: str(v).replace(" ", "_"))
async def test_each_screen_key_does_what_the_help_says(screen: str, key: str) -> None:
    app = ConsoleApp("/nonexistent.sock", link=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press(screen[0])
        app.post_message(StatusUpdate(parse_status({"state": "idle", **TUNABLES})))
        app.query_one(DemoView).show_list([{"name": "tour", "description": "a"}, {"name": "lab2", "description": "b"}])
        await pilot.pause()
        await SCREEN_KEY_EFFECTS[screen, key](pilot, app)


def test_the_runtime_log_comes_in_once_and_in_order() -> None:
    assert new_lines((), ("a", "b")) == ("a", "b")
    assert new_lines(("a", "b", "c"), ("b", "c", "d", "e")) == ("d", "e")
    assert new_lines(("a", "b"), ("a", "b")) == ()
    assert new_lines(("x",), ("y",)) == ("y",)


@pytest.mark.parametrize("path, unit", [("controller.velocity.kp", "N*m*s/rad"), ("controller.position.kp", "1/s"),
                                        ("reference.to_s", "s"), ("metrics.settle_band", "share")])
def test_tune_bounds_have_units(path: str, unit: str) -> None:
    assert unit_of(path) == unit
