"""Preset browser: every preset file with its description, rig and kind, a preview
of its parameters, and its validation errors in place (never a traceback).

The console may not import the layers above config, whose checks (the identification's,
the course's) a preset must also pass to start; so the check is handed in: `motionbench
console` hands in runtime.presets.load_preset, the one the runtime starts presets with."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from textual.app import ComposeResult
from textual.containers import Horizontal, VerticalScroll
from textual.widgets import OptionList, Static
from textual.widgets.option_list import Option

from runtime.config.load import Experiment, get_path, list_presets, read_checked_experiment
from runtime.config.schema import unused_settings
from runtime.errors import ConfigError


PREVIEW_SECTIONS = ("excitation", "prefilter", "measurement_filter", "control_filter", "shaper", "feedforward",
                    "disturbance_observer", "state_feedback", "ilc", "repetitive", "mimo", "robust", "baseline",
                    "variants", "reference", "load_torque", "controller", "safety")
"""The preset's sections the detail pane shows, in this order: the lab's own part first
(a notch, a shaper, a learning law, ...; what sets it apart from lab 1), then what every
preset has. Name, rig, kind, duration and the tunables are shown above them."""

PREVIEW_WIDTH = 46
"""The YAML's line width: the detail pane's at 80 columns, so that YAML wraps a line
with its indentation instead of the pane wrapping it to the left edge."""

PresetLoader = Callable[[Path], Experiment]
"""Reads and checks one preset file; raises ConfigError with every problem."""


@dataclass(frozen=True)
class PresetEntry:
    """One preset file as the browser shows it."""

    path: Path
    name: str
    description: str
    rig: str = ""
    kind: str = ""
    duration_s: float = 0.0
    tunable: tuple[tuple[str, float, float], ...] = ()
    start_values: tuple[tuple[str, float], ...] = ()  # each tunable's value in the preset (the start dialog)
    preview: str = ""
    problems: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()  # settings that do not act in the preset's own run (unused_settings)

    @property
    def valid(self) -> bool:
        return not self.problems


def read_presets(folder: Path | None = None, load: PresetLoader = read_checked_experiment) -> list[PresetEntry]:
    """Load and validate every preset of a folder (`presets_dir()` when None) with `load`
    (by default config's checks only: runtime.config.load.read_checked_experiment)."""
    return [_entry(path, name, description, load) for path, name, description in list_presets(folder)]


def _entry(path: Path, name: str, description: str, load: PresetLoader) -> PresetEntry:
    try:
        exp = load(path)
    except ConfigError as exc:
        return PresetEntry(path, name, "", problems=tuple(exc.problems))  # list_presets' description is the 1st problem
    preset = exp.preset
    dumped = preset.model_dump(mode="json", include=set(PREVIEW_SECTIONS), exclude_none=True)
    body = {key: dumped[key] for key in PREVIEW_SECTIONS if dumped.get(key) not in (None, [], {})}
    tunable = tuple((p, b.min, b.max) for p, b in preset.tunable.items())
    return PresetEntry(path, preset.name, preset.description, exp.rig.name, preset.kind, preset.duration_s,
                       tunable, _start_values(preset), yaml.safe_dump(body, sort_keys=False, default_flow_style=False, width=PREVIEW_WIDTH),
                       notes=tuple(unused_settings(preset)))


def _start_values(preset: Any) -> tuple[tuple[str, float], ...]:
    """Each tunable parameter's value in the preset (a path the schema leaves unset: left out)."""
    values = []
    for path in preset.tunable:
        try:
            value = get_path(preset, path)
        except KeyError:
            continue
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            values.append((path, float(value)))
    return tuple(values)


def describe(entry: PresetEntry) -> str:
    """The detail pane's text (Rich markup) for one preset."""
    head = f"[b]{entry.name}[/b]  ({entry.path.name})\n{entry.description}\n"
    if not entry.valid:
        lines = "\n".join(f"[red]- {_escape(p)}[/red]" for p in entry.problems)
        return f"{head}\n[b red]INVALID: this preset cannot start[/b red]\n{lines}"
    tunables = "\n".join(f"  {p}: [{lo:g}, {hi:g}]" for p, lo, hi in entry.tunable) or "  none"
    notes = "".join(f"[b]note[/b] {_escape(n)}\n" for n in entry.notes)
    return (f"{head}[b]s[/b] starts; [b]Enter[/b]: duration and overrides first\n"
            f"rig {entry.rig} - kind {entry.kind} - {entry.duration_s:g} s\n"
            f"[b]tunable live[/b]\n{tunables}\n{notes}[b]parameters[/b]\n{_escape(entry.preview)}")


def _escape(text: str) -> str:
    return text.replace("[", r"\[")


class PresetsView(Horizontal):
    """Preset list (left) and the selected preset's details (right)."""

    def __init__(self, folder: Path | None = None, load: PresetLoader = read_checked_experiment) -> None:
        super().__init__(id="presets-view")
        self.folder = folder
        self.load = load
        self.entries: list[PresetEntry] = []

    def compose(self) -> ComposeResult:
        yield OptionList(id="preset-list")
        with VerticalScroll(id="preset-detail-scroll"):
            yield Static("", id="preset-detail")

    def on_mount(self) -> None:
        self.reload()

    def reload(self) -> None:
        self.entries = read_presets(self.folder, self.load)
        options = self.query_one("#preset-list", OptionList)
        options.clear_options()
        options.add_options([Option(e.name if e.valid else f"! {e.name} (invalid)") for e in self.entries])
        if self.entries:
            options.highlighted = 0
            self._show(0)

    @property
    def selected(self) -> PresetEntry | None:
        index = self.query_one("#preset-list", OptionList).highlighted
        return self.entries[index] if index is not None and index < len(self.entries) else None

    def on_option_list_option_highlighted(self, event: OptionList.OptionHighlighted) -> None:
        self._show(event.option_index)

    def _show(self, index: int) -> None:
        self.query_one("#preset-detail", Static).update(describe(self.entries[index]))
        self.query_one("#preset-detail-scroll", VerticalScroll).scroll_home(animate=False)  # each from its name
