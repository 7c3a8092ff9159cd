"""The start dialog (issue 13.5): Enter on a preset opens it with the defaults filled in,
Escape cancels, a value the runtime refuses is shown in the runtime's words in the dialog
(which stays open), a corrected value starts the run with it."""

from __future__ import annotations

import pytest
from textual import events
from textual.widgets import Input

from console.app import ConsoleApp
from console.views.start import StartDialog, field_id, parse_extra
from tests.console.conftest import RuntimeProcess
from tests.console.pilot import connected, logged, until


async def choose(pilot, app: ConsoleApp, preset: str) -> None:
    await pilot.press("1")
    names = [e.name for e in app.query_one("PresetsView").entries]
    await pilot.press("home", *["down"] * names.index(preset))


def field(app: ConsoleApp, path: str) -> Input:
    return app.screen.query_one(f"#{field_id(path)}", Input)


async def retype(pilot, app: ConsoleApp, path: str, text: str) -> None:
    field(app, path).focus()
    await pilot.press("end", *["backspace"] * 20, *text)


async def test_enter_opens_the_dialog_with_the_defaults_and_escape_cancels() -> None:
    app = ConsoleApp("/nonexistent.sock", link=False, start_overrides={"duration_s": 7.5})
    async with app.run_test(size=(80, 24)) as pilot:
        await choose(pilot, app, "velocity-pi")
        await pilot.press("enter")
        assert isinstance(app.screen, StartDialog)
        assert field(app, "duration_s").value == "7.5"  # the console's --set wins over the preset's
        assert field(app, "controller.velocity.kp").value == "0.04"  # a tunable, as the preset has it
        assert app.focused is field(app, "duration_s")
        await pilot.press("escape")
        assert not isinstance(app.screen, StartDialog)
        assert not logged(app, "start")  # nothing was sent


async def test_tab_reaches_every_field_also_when_the_keys_come_in_one_read() -> None:
    """The gains and the other overrides are reached from the keyboard (Tab had no effect in an
    input: the app refused every action there but the E-stop and Escape), and text typed right
    behind a Tab, queued in one read as over a slow SSH link, goes to the field Tab moved to."""
    app = ConsoleApp("/nonexistent.sock", link=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await choose(pilot, app, "velocity-pi")
        await pilot.press("enter")
        await pilot.press("tab")
        assert app.focused is field(app, "controller.velocity.kp")
        await pilot.press("shift+tab")
        assert app.focused is field(app, "duration_s")
        burst = [("tab", "\t")] * 3 + [(c, c) for c in "seed"] + [("equals_sign", "="), ("3", "3")]
        for key, character in burst:
            app.post_message(events.Key(key, character))
        await pilot.pause(0.2)
        extra = app.screen.query_one("#start-extra", Input)
        assert app.focused is extra and extra.value == "seed=3"
        assert field(app, "duration_s").value == "3" and field(app, "controller.velocity.ki").value == "0.3"


def test_other_overrides_are_path_value_pairs() -> None:
    assert parse_extra("reference.step_rad_s=20; seed = 3,") == {"reference.step_rad_s": "20", "seed": "3"}
    with pytest.raises(ValueError, match="is not path=value"):
        parse_extra("reference.step_rad_s")


@pytest.mark.slow
@pytest.mark.rt
async def test_a_refused_value_is_shown_in_the_dialog_and_a_corrected_one_starts(make_app,
                                                                                runtime: RuntimeProcess) -> None:
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await connected(pilot)
        await choose(pilot, app, "velocity-pi")
        await pilot.press("enter")
        assert field(app, "duration_s").value == "30"
        await retype(pilot, app, "duration_s", "-1")
        await pilot.press("enter")
        error = app.screen.query_one("#start-error")
        await until(pilot, lambda: "not started" in str(error.render()), what="the refusal in the dialog")
        words = str(error.render())
        assert "duration_s" in words and "greater than 0" in words, words
        assert isinstance(app.screen, StartDialog) and runtime.status()["state"] == "idle"
        await retype(pilot, app, "duration_s", "4")
        await pilot.press("enter")
        await until(pilot, lambda: not isinstance(app.screen, StartDialog), what="the dialog to close")
        await until(pilot, lambda: app.view.state == "running", what="the run")
        assert app.view.duration_s == 4.0 and app.active_tab == "run"
        # the test runtime drives its own rig: the start says which rig runs, not only the preset's
        assert logged(app, "started velocity-pi on sim-console-test, this runtime's rig (the preset names sim-paper)")
