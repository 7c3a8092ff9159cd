"""Without a UTF-8 locale (a POSIX locale over SSH) the console draws in ASCII and says how
to fix it (issue 13.6)."""

from __future__ import annotations

import pytest

from console.app import ConsoleApp
from console.messages import StatusUpdate
from console.status import parse_status
from console.terminal import LOCALE_HINT, ascii_only, utf8_locale
from tests.console.pilot import logged


@pytest.mark.parametrize("environ, utf8", [
    ({"LANG": "C.UTF-8"}, True), ({"LANG": "en_US.utf8"}, True), ({"LANG": "C"}, False), ({}, False),
    ({"LANG": "C.UTF-8", "LC_ALL": "POSIX"}, False), ({"LANG": "C", "LC_CTYPE": "de_DE.UTF-8"}, True),
    ({"LC_ALL": "sr_RS.UTF-8@latin"}, True),
])
def test_the_locale_is_read_as_setlocale_does(environ: dict, utf8: bool) -> None:
    assert utf8_locale(environ) is utf8


def test_a_vt100_draws_in_ascii_whatever_the_locale() -> None:
    assert ascii_only({"LANG": "C.UTF-8", "TERM": "vt100"}) and not ascii_only({"LANG": "C.UTF-8", "TERM": "xterm"})


async def test_a_posix_locale_draws_ascii_and_says_how_to_fix_it(monkeypatch) -> None:
    for name in ("LC_ALL", "LC_CTYPE"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("LANG", "C")
    app = ConsoleApp("/nonexistent.sock", link=False)
    async with app.run_test(size=(80, 24)) as pilot:
        assert app.has_class("-ascii") and logged(app, LOCALE_HINT) and "LANG=C.UTF-8" in LOCALE_HINT
        await pilot.press("2")
        assert not app.query_one("#run-progress").display
        for k in range(20):
            app.post_message(StatusUpdate(parse_status({"state": "running", "signals": {
                "time_s": 0.1 * k, "motor.velocity_rad_s": float(k % 3)}})))
            await pilot.pause()
        chart = app.query_one("#plot-1").plain()
        assert chart.isascii() and "#" in chart
