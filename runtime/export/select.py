"""What of a run goes out: channels by glob, a time window, and the run's properties as
metadata (preset and rig YAML, parameters, code version, units)."""

from __future__ import annotations

import fnmatch
import json
from dataclasses import replace
from typing import Any

import numpy as np

from runtime.errors import RecordingError
from runtime.export.units import unit_of
from runtime.telemetry.dataframe import RunData

INDEX_COLUMNS = ("cycle", "time_s")
FREQUENCY_INDEX = "frequency_hz"


def _matches(name: str, globs: tuple[str, ...]) -> bool:
    return not globs or any(fnmatch.fnmatchcase(name, glob) for glob in globs)


def select(run: RunData, globs: tuple[str, ...] = (), from_s: float | None = None,
           to_s: float | None = None) -> RunData:
    """The run restricted to the channels matching any glob (all when none is given) and to
    the samples and events with from_s <= time_s <= to_s.

    Raises:
        RecordingError: no channel matches, or the window is empty or reversed.
    """
    if from_s is not None and to_s is not None and to_s < from_s:
        raise RecordingError(f"--from {from_s:g} --to {to_s:g}: the window ends before it starts")
    names = [c for c in run.channels if _matches(c, globs)]
    freq_names = [c for c in run.frequency if c != FREQUENCY_INDEX and _matches(c, globs)]
    if not names and not freq_names:
        raise RecordingError(f"{run.path}: no channel matches {' '.join(globs)} "
                             f"(channels: {', '.join(run.channels)})")
    t = run.signals["time_s"]
    keep = np.ones(len(t), dtype=bool)
    if from_s is not None:
        keep &= t >= from_s
    if to_s is not None:
        keep &= t <= to_s
    if names and not np.any(keep):
        raise RecordingError(f"{run.path}: no sample between {from_s} s and {to_s} s "
                             f"(the run spans {t[0]:g} .. {t[-1]:g} s)" if len(t) else f"{run.path}: no samples")
    signals = {name: run.signals[name][keep] for name in (*INDEX_COLUMNS, *names)}
    frequency = {name: run.frequency[name] for name in (FREQUENCY_INDEX, *freq_names)} if freq_names else {}
    return replace(run, signals=signals, events=_events_within(run.events, from_s, to_s), frequency=frequency)


def _events_within(events: dict[str, list[Any]], from_s: float | None, to_s: float | None) -> dict[str, list[Any]]:
    rows = [i for i, t in enumerate(events["time_s"])
            if (from_s is None or t >= from_s) and (to_s is None or t <= to_s)]
    return {key: [values[i] for i in rows] for key, values in events.items()}


def metadata(run: RunData) -> dict[str, Any]:
    """The run's properties, flat, for a sidecar file, Parquet schema metadata or a .mat struct."""
    props = run.properties
    preset, rig, code = props.get("preset", {}), props.get("rig", {}), props.get("code", {})
    parameters = dict(props.get("parameters", {}))
    values = parameters.pop("values", "{}")
    return {
        "source": str(run.path),
        "recording_id": run.recording_id,
        "preset_name": preset.get("name", ""),
        "preset_file": preset.get("file", ""),
        "preset_yaml": preset.get("yaml", ""),
        "rig_name": rig.get("name", ""),
        "rig_file": rig.get("file", ""),
        "rig_yaml": rig.get("yaml", ""),
        "parameters": values,  # the validated preset as run, JSON
        "overrides": json.dumps(parameters),  # the --set values, JSON
        "code_version": code.get("version", ""),
        "code_commit": code.get("commit", ""),
        "units": {name: unit_of(name) for name in (*run.signals, *run.frequency)},
    }
