"""Read a saved .rrd back with rerun's own tooling (`rerun.chunk.RrdReader`).

For tests, reports and offline analysis of a run written by `forwarder.Forwarder`:
the scalar channels, the cycle index, the events and the recording properties.
"""

from __future__ import annotations

import json
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from rerun.chunk import RrdReader

from .entities import (
    CYCLE_TIMELINE,
    EVENTS_ENTITY,
    TELEMETRY_PROPERTY,
    TIME_TIMELINE,
    channel_name,
    entity_path,
)
from .events import Event

_PROPERTIES = "/__properties"
_SCALARS = "Scalars:scalars"
_TEXT, _LEVEL = "TextLog:text", "TextLog:level"


@dataclass
class Recording:
    """What a recording holds, per channel sorted by cycle."""

    path: Path
    application_id: str
    recording_id: str
    cycles: np.ndarray  # int64, every cycle that has a sample of any channel, ascending
    time_s: np.ndarray  # float64 per entry of `cycles` (the `time` timeline, ns resolution; NaN if none)
    signals: dict[str, np.ndarray]  # channel -> float64 values sorted by cycle
    signal_cycles: dict[str, np.ndarray]  # channel -> the cycle of each value
    events: list[tuple[int, str, str]]  # (cycle, level, text), in cycle order
    event_records: list[Event]  # the same events with kind, time and data
    properties: dict[str, dict[str, str]]
    blueprint_count: int = 0  # blueprint stores found in the file
    has_footer: bool = True
    chunk_count: int = 0
    truncated_bytes: int = 0  # of a killed writer's last, partly written message: not read


def _first_strings(col: pa.ChunkedArray | pa.Array) -> list[str | None]:
    out: list[str | None] = []
    for item in col.to_pylist():
        out.append(item[0] if item else None)
    return out


def _flat_float(col: pa.Array) -> np.ndarray:
    """A list<double> column with one value per row as float64 (NaN for empty rows)."""
    if isinstance(col, pa.ChunkedArray):
        col = col.combine_chunks()
    lengths = pc.list_value_length(col).to_numpy(zero_copy_only=False)
    if col.null_count == 0 and np.all(lengths == 1):
        return col.flatten().to_numpy(zero_copy_only=False).astype(np.float64, copy=False)
    return np.array([v[0] if v else np.nan for v in col.to_pylist()], dtype=np.float64)


def _times(batch: pa.RecordBatch) -> tuple[np.ndarray, np.ndarray | None]:
    names = batch.schema.names
    cycles = batch.column(names.index(CYCLE_TIMELINE)).to_numpy(zero_copy_only=False).astype(np.int64)
    t = None
    if TIME_TIMELINE in names:
        t = batch.column(names.index(TIME_TIMELINE)).cast(pa.int64()).to_numpy(zero_copy_only=False)
    return cycles, t


# rerun's framing (re_log_encoding, rrd/headers.rs): a 12-byte stream header ("RRF2",
# version, options), then messages of a 16-byte header (kind u64 LE, payload length u64 LE)
# and the payload; kinds 0 (end) to 3
_RRD_FOURCC, _STREAM_HEADER_BYTES, _MESSAGE_HEADER_BYTES, _MESSAGE_KINDS = b"RRF2", 12, 16, range(4)


def read_recording(path: str | Path) -> Recording:
    """Read the first recording of a .rrd written by the forwarder.

    A file whose writer was killed has no footer (read all the same, `has_footer` False)
    and may end inside a message: rerun's reader refuses the whole file then, so it is read
    up to its last whole message (`truncated_bytes` says how much was dropped).

    Raises:
        ValueError: not a recording, or not readable even up to its last whole message.
    """
    path = Path(path)
    try:
        return _read_rrd(path, path)
    except RuntimeError as exc:  # rerun's reader: e.g. "Message payload ... exceeds file size"
        if not path.is_file():
            raise ValueError(f"{path}: no such recording file") from None
        size = path.stat().st_size
        whole = whole_messages_bytes(path)
        if whole is None or whole >= size:
            raise ValueError(f"{path}: not a readable recording: {exc}") from None
    with tempfile.TemporaryDirectory(prefix="motionbench-readback-") as folder:
        cut = Path(folder) / path.name
        with path.open("rb") as source, cut.open("wb") as target:
            target.write(source.read(whole))
        try:
            rec = _read_rrd(cut, path)
        except RuntimeError as exc:
            raise ValueError(f"{path}: not readable even up to its last whole message: {exc}") from None
    rec.truncated_bytes = size - whole
    return rec


def whole_messages_bytes(path: Path) -> int | None:
    """Length of the file's first stream up to its last complete message, by rerun's
    framing; None if it does not start as an .rrd."""
    size = path.stat().st_size
    with path.open("rb") as file:
        if file.read(4) != _RRD_FOURCC or size < _STREAM_HEADER_BYTES:
            return None
        offset = _STREAM_HEADER_BYTES
        while offset + _MESSAGE_HEADER_BYTES <= size:
            file.seek(offset)
            header = file.read(_MESSAGE_HEADER_BYTES)
            kind, length = int.from_bytes(header[:8], "little"), int.from_bytes(header[8:], "little")
            end = offset + _MESSAGE_HEADER_BYTES + length
            if kind not in _MESSAGE_KINDS or end > size:
                break
            offset = end
            if kind == 0:  # end of stream: a footer or another stream follows, whole
                return size
    return offset


def _read_rrd(path: Path, shown: Path) -> Recording:
    """read_recording of a file rerun's reader accepts; `shown` is the path it reports."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        reader = RrdReader(path)
    has_footer = not any("footer" in str(w.message) for w in caught)
    stores = reader.recordings()
    if not stores:
        raise ValueError(f"{shown}: no recording in the file")
    store = stores[0]

    per_path: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray | None]]] = {}
    ev_rows: list[tuple[int, int, str, str, str, str]] = []  # cycle, time_ns, level, text, kind, data
    properties: dict[str, dict[str, str]] = {}
    chunks = 0
    for chunk in reader.stream(store=store):
        chunks += 1
        ep = chunk.entity_path
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if ep.startswith(_PROPERTIES + "/"):
            prop = properties.setdefault(ep[len(_PROPERTIES) + 1:], {})
            for i, fld in enumerate(batch.schema):
                md = fld.metadata or {}
                if md.get(b"rerun:kind") != b"data":
                    continue
                values = _first_strings(batch.column(i))
                if values and values[-1] is not None:  # static: the last write wins
                    prop[md.get(b"rerun:component", fld.name.encode()).decode()] = str(values[-1])
            continue
        if ep.startswith(_PROPERTIES) or CYCLE_TIMELINE not in names:
            continue
        if ep == "/" + EVENTS_ENTITY and _TEXT in names:
            cycles, t = _times(batch)
            texts = _first_strings(batch.column(names.index(_TEXT)))
            levels = _first_strings(batch.column(names.index(_LEVEL))) if _LEVEL in names else [None] * len(texts)
            kinds = _first_strings(batch.column(names.index("kind"))) if "kind" in names else [None] * len(texts)
            datas = _first_strings(batch.column(names.index("data"))) if "data" in names else [None] * len(texts)
            for i in range(len(texts)):
                ev_rows.append((int(cycles[i]), int(t[i]) if t is not None else 0, levels[i] or "INFO",
                                texts[i] or "", kinds[i] or "", datas[i] or "{}"))
            continue
        if _SCALARS in names:
            cycles, t = _times(batch)
            values = _flat_float(batch.column(names.index(_SCALARS)))
            per_path.setdefault(ep, []).append((cycles, values, t))

    # channel names: exactly as recorded when the forwarder said which they were
    known = {}
    channels_json = properties.get(TELEMETRY_PROPERTY, {}).get("channels")
    if channels_json:
        for ch in json.loads(channels_json):
            try:
                known["/" + entity_path(ch)] = ch
            except ValueError:
                pass

    signals: dict[str, np.ndarray] = {}
    signal_cycles: dict[str, np.ndarray] = {}
    time_cycles: list[np.ndarray] = []
    time_ns: list[np.ndarray] = []
    for ep, parts in per_path.items():
        cyc = np.concatenate([p[0] for p in parts])
        val = np.concatenate([p[1] for p in parts])
        order = np.argsort(cyc, kind="stable")
        name = known.get(ep, channel_name(ep))
        signals[name] = val[order]
        signal_cycles[name] = cyc[order]
        for c_arr, _, t_arr in parts:  # every cycle's time, from whichever channel has it
            if t_arr is not None:
                time_cycles.append(c_arr)
                time_ns.append(t_arr)
    if signal_cycles:
        cycles = np.unique(np.concatenate(list(signal_cycles.values())))
    else:
        cycles = np.empty(0, dtype=np.int64)
    time_s = np.full(len(cycles), np.nan)
    if time_cycles:
        tc, first = np.unique(np.concatenate(time_cycles), return_index=True)
        tn = np.concatenate(time_ns)[first]
        where = np.searchsorted(tc, cycles)
        ok = (where < len(tc)) & (tc[np.minimum(where, len(tc) - 1)] == cycles)
        time_s[ok] = tn[where[ok]] / 1e9

    ev_rows.sort(key=lambda r: r[0])
    events = [(c, lvl, text) for c, _, lvl, text, _, _ in ev_rows]
    records = []
    for c, t_ns, _, text, kind, data in ev_rows:
        body = text[len(kind) + 2:] if kind and text.startswith(kind + ": ") else ("" if text == kind else text)
        try:
            parsed = json.loads(data)
        except ValueError:
            parsed = {"raw": data}
        records.append(Event(c, t_ns / 1e9, kind, body, parsed if isinstance(parsed, dict) else {"value": parsed}))

    return Recording(
        path=shown,
        application_id=store.application_id,
        recording_id=store.recording_id,
        cycles=cycles.astype(np.int64),
        time_s=time_s,
        signals=signals,
        signal_cycles=signal_cycles,
        events=events,
        event_records=records,
        properties=properties,
        blueprint_count=len(reader.blueprints()),
        has_footer=has_footer,
        chunk_count=chunks,
    )


def blueprint_views(path: str | Path) -> list[dict[str, object]]:
    """The views of the (first) blueprint stored in a .rrd: class, name, origin, contents."""
    reader = RrdReader(path)
    stores = reader.blueprints()
    if not stores:
        return []
    views: dict[str, dict[str, object]] = {}
    for chunk in reader.stream(store=stores[0]):
        ep = chunk.entity_path
        if not ep.startswith("/view/"):
            continue
        view_id = ep.split("/")[2]
        view = views.setdefault(view_id, {})
        batch = chunk.to_record_batch()
        for key, col in (("class", "ViewBlueprint:class_identifier"), ("name", "ViewBlueprint:display_name"),
                         ("origin", "ViewBlueprint:space_origin")):
            if col in batch.schema.names:
                view[key] = _first_strings(batch.column(batch.schema.names.index(col)))[-1]
        if "ViewContents:query" in batch.schema.names:
            view["contents"] = batch.column(batch.schema.names.index("ViewContents:query")).to_pylist()[-1]
    return list(views.values())
