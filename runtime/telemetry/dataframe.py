"""A recording as tables, through rerun's own dataframe API (no parsing of the file here).

`load_run(path)` materialises the .rrd's first recording into a chunk store
(`rerun.chunk.RrdReader(...).stream().collect()`) and queries it with
`ChunkStore.reader(index, contents)`, the DataFusion view of rerun 0.41 that replaced
`rr.dataframe.load_recording(...).view(...).select()`:

* the signals: one row per cycle that has a sample, on the `cycle` timeline with the
  `time` timeline beside it, one float64 column per channel (NaN where a channel has no
  sample in that cycle);
* the events (`/events` TextLogs with their kind and JSON data) as their own table;
* the recording properties (preset and rig YAML, parameters, code version), static;
* for identification runs, the results on the `frequency_mhz` timeline (FRF with bounds,
  the fitted responses, coherence) and the fitted model text.

Every other module works on the numpy arrays of `RunData`, so rerun stays in here.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from runtime.errors import RecordingError

from .entities import CYCLE_TIMELINE, EVENTS_ENTITY, TELEMETRY_PROPERTY, TIME_TIMELINE, channel_name
from .ident_log import FREQUENCY_TIMELINE, ROOT as IDENT_ROOT

_RRD_MAGIC = b"RRF2"
_PROPERTY_PREFIX = "property:"
_SCALARS = ":Scalars:scalars"
_EVENT_FIELDS = {"TextLog:level": "level", "kind": "kind", "TextLog:text": "text", "data": "data"}


@dataclass
class RunData:
    """One recording as arrays: signals per cycle, events, properties, identification."""

    path: Path
    recording_id: str
    signals: dict[str, np.ndarray]  # "cycle" (int64), "time_s", then every channel (float64)
    events: dict[str, list[Any]]  # cycle, time_s, level, kind, text, data (JSON text)
    properties: dict[str, dict[str, str]]
    frequency: dict[str, np.ndarray] = field(default_factory=dict)  # "frequency_hz" + identification series
    ident_model: dict[str, Any] = field(default_factory=dict)  # structure -> params, std, chi2_reduced

    @property
    def channels(self) -> list[str]:
        """The recorded channels, without the two index columns."""
        return [name for name in self.signals if name not in ("cycle", "time_s")]

    @property
    def preset_name(self) -> str:
        return self.properties.get("preset", {}).get("name", self.path.stem)


def _check_file(path: Path) -> None:
    """One line a user can act on for a file that is not there or not an .rrd."""
    if not path.exists():
        raise RecordingError(f"{path}: no such file")
    if path.is_dir():
        raise RecordingError(f"{path}: a folder, not an .rrd recording")
    with path.open("rb") as handle:
        head = handle.read(len(_RRD_MAGIC))
    if head != _RRD_MAGIC:
        raise RecordingError(f"{path}: not a rerun recording (an .rrd file starts with {_RRD_MAGIC.decode()})")


def _collect(path: Path) -> tuple[Any, str]:
    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a crashed run's file has no footer: still readable
            reader = RrdReader(path)
            stores = reader.recordings()
            if not stores:
                raise RecordingError(f"{path}: holds no recording (only a blueprint?)")
            return reader.stream(store=stores[0]).collect(), stores[0].recording_id
    except (RuntimeError, ValueError, OSError) as exc:
        detail = str(exc).split(": ", 1)[-1]
        raise RecordingError(f"{path}: truncated or damaged recording, cannot be read ({detail})") from None


def load_run(path: str | Path) -> RunData:
    """Read the first recording of an .rrd as arrays.

    Raises:
        RecordingError: no such file, not an .rrd, truncated or without any recording.
    """
    path = Path(path)
    _check_file(path)
    store, recording_id = _collect(path)
    properties = _properties(store)
    recorded = properties.get(TELEMETRY_PROPERTY, {}).get("channels")
    signals, events = _signals_and_events(store, path, json.loads(recorded) if recorded else [])
    return RunData(path, recording_id, signals, events, properties, _frequency_table(store), _ident_model(store))


def _query(store: Any, index: str | None, contents: str | list[str]) -> pa.Table:
    return store.reader(index=index, contents=contents).to_arrow_table()


def _timelines(store: Any) -> set[str]:
    return {column.name for column in store.schema().index_columns()}


def _signals_and_events(store: Any, path: Path, order: list[str]) -> tuple[dict[str, np.ndarray], dict[str, list[Any]]]:
    """The signals of every cycle with a sample (an event-only cycle, e.g. the run's end, is
    only in the events), in the forwarder's channel order (`order`), the rest after."""
    if CYCLE_TIMELINE not in _timelines(store):
        raise RecordingError(f"{path}: a rerun recording, but not of a motionbench run (no `cycle` timeline)")
    table = _query(store, CYCLE_TIMELINE, ["/**", f"-/{IDENT_ROOT}/**"]).sort_by(CYCLE_TIMELINE)
    scalar_columns = [name for name in table.column_names if name.endswith(_SCALARS)]
    has_sample = np.zeros(table.num_rows, dtype=bool)
    columns: dict[str, np.ndarray] = {}
    for name in scalar_columns:
        values, present = _scalar_values(table.column(name))
        columns[channel_name(name[: -len(_SCALARS)])] = values
        has_sample |= present
    cycles = table.column(CYCLE_TIMELINE).to_numpy().astype(np.int64)
    time_s = _seconds(table.column(TIME_TIMELINE)) if TIME_TIMELINE in table.column_names else np.full(len(cycles), np.nan)
    signals = {"cycle": cycles[has_sample], "time_s": time_s[has_sample]}
    for name in [c for c in order if c in columns] + sorted(c for c in columns if c not in order):
        signals[name] = columns[name][has_sample]
    return signals, _events(table, cycles, time_s)


def _scalar_values(column: pa.ChunkedArray) -> tuple[np.ndarray, np.ndarray]:
    """A list<double> column with at most one value per row: (float64 values, present mask)."""
    array = column.combine_chunks()
    present = ~np.asarray(array.is_null().to_numpy(zero_copy_only=False), dtype=bool)
    lengths = np.zeros(len(array), dtype=np.int64)
    lengths[present] = np.asarray(array.value_lengths().fill_null(0).to_numpy(zero_copy_only=False))[present]
    if np.any(lengths > 1):
        raise RecordingError("a scalar channel holds several values in one cycle: not a motionbench recording")
    present &= lengths > 0
    values = np.full(len(array), np.nan)
    flat = array.flatten().to_numpy(zero_copy_only=False).astype(np.float64)
    values[present] = flat
    return values, present


def _seconds(column: pa.ChunkedArray) -> np.ndarray:
    nanoseconds = column.cast(pa.int64()).to_numpy(zero_copy_only=False)
    return np.asarray(nanoseconds, dtype=np.float64) / 1e9


def _first(column: pa.ChunkedArray) -> list[str | None]:
    return [item[0] if item else None for item in column.to_pylist()]


def _events(table: pa.Table, cycles: np.ndarray, time_s: np.ndarray) -> dict[str, list[Any]]:
    prefix = f"/{EVENTS_ENTITY}:"
    found = {key: _first(table.column(prefix + name)) for name, key in _EVENT_FIELDS.items()
             if prefix + name in table.column_names}
    rows = [i for i, text in enumerate(found.get("text", [])) if text is not None]
    events: dict[str, list[Any]] = {"cycle": [int(cycles[i]) for i in rows], "time_s": [float(time_s[i]) for i in rows]}
    defaults = {"level": "INFO", "kind": "", "text": "", "data": "{}"}
    for key, default in defaults.items():
        values = found.get(key, [None] * table.num_rows)
        events[key] = [values[i] if values[i] is not None else default for i in rows]
    return events


def _properties(store: Any) -> dict[str, dict[str, str]]:
    table = _query(store, None, "/__properties/**")
    out: dict[str, dict[str, str]] = {}
    for name in table.column_names:
        if not name.startswith(_PROPERTY_PREFIX):
            continue
        group, _, key = name[len(_PROPERTY_PREFIX):].partition(":")
        values = [v for v in _first(table.column(name)) if v is not None]
        if values:
            out.setdefault(group, {})[key] = str(values[-1])
    return out


def _frequency_table(store: Any) -> dict[str, np.ndarray]:
    """The identification series on `frequency_mhz` (merged in after the run), if any."""
    if FREQUENCY_TIMELINE not in _timelines(store):
        return {}
    table = _query(store, FREQUENCY_TIMELINE, f"/{IDENT_ROOT}/**").sort_by(FREQUENCY_TIMELINE)
    out = {"frequency_hz": table.column(FREQUENCY_TIMELINE).to_numpy().astype(np.float64) / 1000.0}
    for name in table.column_names:
        if name.endswith(_SCALARS):
            out[channel_name(name[: -len(_SCALARS)])] = _scalar_values(table.column(name))[0]
    return out


def _ident_model(store: Any) -> dict[str, Any]:
    if FREQUENCY_TIMELINE not in _timelines(store):
        return {}
    table = _query(store, None, f"/{IDENT_ROOT}/model")
    texts = [name for name in table.column_names if name.endswith("TextDocument:text")]
    if not texts:
        return {}
    values = [v for v in _first(table.column(texts[0])) if v]
    return json.loads(values[-1]) if values else {}
