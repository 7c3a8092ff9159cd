"""Without a UTF-8 locale (a POSIX locale over SSH) the console draws in ASCII and says how
to fix it (issue 13.6)."""

from __future__ import annotations

import os
import textwrap
import subprocess
import sys
from pathlib import Path

import pytest

from console.app import ConsoleApp
from console.messages import StatusUpdate
from console.status import parse_status
from console.terminal import LOCALE_HINT, ascii_only, launch_environ, utf8_locale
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


def test_the_locale_cpython_coerced_at_start_is_not_taken_for_the_operators(tmp_path) -> None:
    started = tmp_path / "environ"
    started.write_bytes(b"PATH=/usr/bin\0TERM=screen\0")  # a plain SSH login: no locale at all
    coerced = {"PATH": "/usr/bin", "TERM": "screen", "LC_CTYPE": "C.UTF-8"}  # what os.environ then holds
    assert not utf8_locale(launch_environ(coerced, started)) and ascii_only(launch_environ(coerced, started))
    started.write_bytes(b"LC_CTYPE=C.UTF-8\0")  # the operator's own setting stays
    assert utf8_locale(launch_environ(coerced, started))
    assert launch_environ(coerced, tmp_path / "no-proc") is coerced


def test_a_console_started_without_a_locale_draws_in_ascii() -> None:
    """End to end: a new interpreter in the POSIX locale (PEP 538 coerces it to C.UTF-8)."""
    env = {key: value for key, value in os.environ.items() if not key.startswith(("LC_", "LANG"))}
    probe = "from console.app import ConsoleApp; print(ConsoleApp('/nonexistent.sock', link=False).ascii_only)"
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=120,
                         cwd=Path(__file__).resolve().parents[2], check=True)
    assert out.stdout.split()[-1] == "True", out


async def test_no_glyph_outside_ascii_on_any_screen_without_a_utf8_locale(monkeypatch) -> None:
    for name in ("LC_ALL", "LC_CTYPE"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("LANG", "C")
    app = ConsoleApp("/nonexistent.sock", link=False)
    async with app.run_test(size=(80, 24), notifications=True) as pilot:  # the hint's toast too
        for key in ("1", "2", "3", "4", "5", "1", "enter", "escape", "question_mark", "escape", "s"):
            await pilot.press(key)  # every tab, the start dialog, the help, a refusal's notification
            await pilot.pause()
            drawn = "".join(segment.text for strip in app.screen._compositor.render_strips() for segment in strip)
            assert drawn.isascii(), (key, sorted({c for c in drawn if not c.isascii()}))


def test_the_hint_fits_the_run_views_two_message_lines_and_names_screens_own_setting() -> None:
    assert len(textwrap.wrap(LOCALE_HINT, 78)) <= 2 and "screen -U" in LOCALE_HINT  # screen's window decodes too
