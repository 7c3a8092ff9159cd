"""The preset browser's detail pane: the lab's own section (the notch of lab 5, the
learning law of lab 12, ...) is shown, first, in lines that fit the pane at 80x24, and
each preset is shown from its name, not scrolled to where the previous one was left."""

from __future__ import annotations

from textual.containers import VerticalScroll

from console.app import ConsoleApp
from console.views.presets import PREVIEW_WIDTH, describe, read_presets


def test_the_labs_own_section_comes_first_in_lines_that_fit_the_pane() -> None:
    entries = {entry.name: entry for entry in read_presets()}
    notch = entries["notch-prefilter"].preview.splitlines()
    assert notch[:3] == ["prefilter:", "  type: notch", "  frequency_hz: 43.315"]
    assert entries["ilc-pd"].preview.startswith("ilc:\n  type: pd\n")
    assert entries["shaper-zv"].preview.startswith("shaper:\n")
    for entry in entries.values():
        assert all(len(line) <= PREVIEW_WIDTH for line in entry.preview.splitlines()), entry.name


async def test_each_preset_is_shown_from_its_name() -> None:
    app = ConsoleApp("/nonexistent.sock", link=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("1", "tab", "pagedown")  # the detail pane, scrolled down
        detail = app.query_one("#preset-detail-scroll", VerticalScroll)
        assert detail.scroll_y > 0
        await pilot.press("shift+tab", "down")
        await pilot.pause()
        assert detail.scroll_y == 0


def test_a_filter_the_run_leaves_out_is_noted_in_the_detail() -> None:
    """lqr-observer's and hinf-mixed's torque filters act in their PI baselines only
    (runtime.config.schema.unused_settings); a preset whose filter is in its loop has no note."""
    entries = {entry.name: entry for entry in read_presets()}
    assert "note[/b] controller.torque_filter acts only with state_feedback: null" in describe(entries["lqr-observer"])
    assert "note[/b] controller.torque_filter acts only with robust: null" in describe(entries["hinf-mixed"])
    assert entries["velocity-pi"].notes == ()
