"""The command palette's entries: every action of the console by name, so an operator who
forgot a key finds it by typing what it does (ctrl+p)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Iterator

from textual.app import SystemCommand

if TYPE_CHECKING:
    from console.app import ConsoleApp

COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("E-STOP", "brake to a safe stop, then torque off (ctrl+e)", "estop"),
    ("Start the selected preset", "s", "start"),
    ("Stop the run", "brake to standstill (x)", "stop"),
    ("Abort the run", "torque off at once (a)", "abort"),
    ("Reset the latch", "after a trip, once the bench stands still (R)", "reset"),
    ("Next plots", "velocity, position, torque groups (p)", "plots"),
    ("Forward to a rerun viewer", "the URL field on Health (v)", "viewer"),
    ("Stop viewer forwarding", "V", "disconnect_viewer"),
    ("Tab: Presets", "1", "tab('presets')"),
    ("Tab: Run", "2", "tab('run')"),
    ("Tab: Tune", "3", "tab('tune')"),
    ("Tab: Health", "4", "tab('health')"),
    ("Tab: Demo", "5", "tab('demo')"),
    ("Help: every key", "? or F1", "help"),
    ("Quit the console", "the runtime stays (q)", "quit"),
)
"""(title, help, action): one per binding of ConsoleApp (tests/console/test_help.py)."""


def palette_commands(app: ConsoleApp) -> Iterator[SystemCommand]:
    for title, help_words, action in COMMANDS:
        yield SystemCommand(title, help_words, lambda action=action: app.run_action(action))
