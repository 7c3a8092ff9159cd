"""The trip banner (issue 13.1): on every screen while tripped or braking, the reason in
words with units and what resets it; black on white on a monochrome terminal."""

from __future__ import annotations

import pytest
from textual.color import Color

from console.app import ConsoleApp
from console.messages import StatusUpdate
from console.status import parse_status
from console.terminal import monochrome
from console.widgets.banner import banner_lines

ESTOP = {"interlock": "estop", "value": 1.0, "threshold": 0.0, "time_s": 24.9, "cycle": 24900,
         "words": "E-stop pressed at 24.90 s"}


def tripped(torque_on: bool, trips: list[dict] = [ESTOP]) -> dict:
    return {"state": "tripped", "live": {"torque_on": 1.0 if torque_on else 0.0}, "trips": trips,
            "run": {"preset": "velocity-pi", "ended": not torque_on}}


def test_a_trip_says_why_in_words_and_what_resets_it() -> None:
    head, todo = banner_lines(parse_status(tripped(torque_on=False)))
    assert head == "!! TRIPPED !! E-stop pressed at 24.90 s"
    assert todo.startswith("torque off - R resets once the bench stands still")


def test_braking_and_later_faults_show() -> None:
    later = {"interlock": "shaft_twist", "words": "shaft_twist: shaft twist 0.06 rad beyond 0.05 rad at 25.00 s"}
    head, todo = banner_lines(parse_status(tripped(torque_on=True, trips=[ESTOP, later])))
    assert head.startswith("!! TRIPPED - BRAKING !! E-stop pressed at 24.90 s") and "+1 later fault" in head
    assert "braking to standstill" in todo
    assert banner_lines(parse_status({"state": "stopping", "live": {"torque_on": 1.0}}))[0].startswith("!! STOPPING")


@pytest.mark.parametrize("state", ["idle", "running"])
def test_no_banner_when_nothing_happened(state: str) -> None:
    assert banner_lines(parse_status({"state": state})) is None


@pytest.mark.parametrize("environ, mono", [({"TERM": "vt100"}, True), ({"TERM": "xterm-256color"}, False),
                                           ({"TERM": "xterm", "NO_COLOR": "1"}, True), ({"TERM": "vt220-am"}, True)])
def test_monochrome_terminals(environ: dict, mono: bool) -> None:
    assert monochrome(environ) is mono


@pytest.mark.parametrize("tab", ["1", "2", "3", "4", "5"])
async def test_the_banner_is_on_every_screen_and_black_on_white_without_colour(tab: str, monkeypatch) -> None:
    monkeypatch.setenv("NO_COLOR", "1")
    app = ConsoleApp("/nonexistent.sock", link=False)
    async with app.run_test(size=(80, 24)) as pilot:
        banner = app.query_one("#banner")
        assert not banner.display
        await pilot.press(tab)
        app.post_message(StatusUpdate(parse_status(tripped(torque_on=False))))
        await pilot.pause()
        assert banner.display and banner.region.width == 80 and banner.region.height >= 2
        assert "E-stop pressed at 24.90 s" in banner.text
        assert app.has_class("-mono")
        assert (banner.styles.background, banner.styles.color) == (Color.parse("white"), Color.parse("black"))
        app.post_message(StatusUpdate(parse_status({"state": "idle"})))
        await pilot.pause()
        assert not banner.display
