"""Write a run's tables as CSV, Parquet or a Matlab .mat file.

Every format carries the same three things (the identification's results as a fourth
table when the run has them):

| format  | signals                        | events               | frf (identification)  | properties |
|---------|--------------------------------|----------------------|-----------------------|------------|
| csv     | OUT.csv, header `name [unit]`  | OUT.events.csv       | OUT.frf.csv           | OUT.meta.json |
| parquet | OUT.parquet, unit per field    | OUT.events.parquet   | OUT.frf.parquet       | schema metadata `motionbench` |
| mat     | one variable per channel       | struct `events`      | struct `frf`          | struct `run`, struct `units` |

Values are written exactly: CSV with 17 significant digits (float64 round-trips), Parquet
and .mat as float64.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from runtime.errors import RecordingError
from runtime.export.select import metadata
from runtime.export.units import header, unit_of
from runtime.telemetry.dataframe import RunData

FORMATS = ("csv", "parquet", "mat")
_EVENT_COLUMNS = ("cycle", "time_s", "level", "kind", "text", "data")
_MATLAB_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")


def sibling(out: Path, part: str) -> Path:
    """OUT.csv -> OUT.events.csv: the file of another table next to the main one."""
    return out.with_name(f"{out.stem}.{part}{out.suffix}")


def write(run: RunData, fmt: str, out: Path) -> list[Path]:
    """Write `run` in `fmt` to `out` (and its siblings); returns the files written."""
    if fmt == "csv":
        return _write_csv(run, out)
    if fmt == "parquet":
        return _write_parquet(run, out)
    if fmt == "mat":
        return [_write_mat(run, out)]
    raise RecordingError(f"--to {fmt}: unknown format (allowed: {', '.join(FORMATS)})")


def _csv_table(path: Path, columns: dict[str, np.ndarray], integer: tuple[str, ...] = ()) -> Path:
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=np.float64) for n in names]) if names else np.empty((0, 0))
    formats = ["%d" if n in integer else "%.17g" for n in names]
    np.savetxt(path, data, fmt=formats, delimiter=",", header=",".join(header(n) for n in names),
               comments="", encoding="utf-8")
    return path


def _write_csv(run: RunData, out: Path) -> list[Path]:
    import csv

    written = [_csv_table(out, run.signals, integer=("cycle",))]
    events = sibling(out, "events")
    with events.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow([header(c) if c == "time_s" else c for c in _EVENT_COLUMNS])
        writer.writerows(zip(*(run.events[c] for c in _EVENT_COLUMNS), strict=True))
    written.append(events)
    if run.frequency:
        written.append(_csv_table(sibling(out, "frf"), run.frequency))
    meta = out.with_name(f"{out.stem}.meta.json")
    meta.write_text(json.dumps(metadata(run), indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    return [*written, meta]


def _arrow_table(columns: dict[str, Any], meta: dict[str, Any] | None = None) -> Any:
    import pyarrow as pa

    fields, arrays = [], []
    for name, values in columns.items():
        array = pa.array(values)
        unit = unit_of(name) if pa.types.is_floating(array.type) or name == "cycle" else None
        fields.append(pa.field(name, array.type, metadata={"unit": unit} if unit else None))
        arrays.append(array)
    schema_meta = {"motionbench": json.dumps(meta, ensure_ascii=False)} if meta else None
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=schema_meta))


def _write_parquet(run: RunData, out: Path) -> list[Path]:
    import pyarrow.parquet as pq

    meta = metadata(run)
    tables = {out: _arrow_table(run.signals, meta), sibling(out, "events"): _arrow_table(run.events, meta)}
    if run.frequency:
        tables[sibling(out, "frf")] = _arrow_table(run.frequency, meta)
    for path, table in tables.items():
        pq.write_table(table, path)
    return list(tables)


def matlab_name(name: str) -> str:
    """A channel's Matlab variable name: "motor.velocity_rad_s" -> "motor_velocity_rad_s"."""
    var = name.replace(".", "_").replace("-", "_")
    if not _MATLAB_NAME.match(var):
        raise RecordingError(f"channel {name!r}: {var!r} is not a Matlab name (letters, digits, _; 63 at most)")
    return var


def _cells(values: list[Any]) -> np.ndarray:
    cells = np.empty((len(values), 1), dtype=object)
    for i, value in enumerate(values):
        cells[i, 0] = str(value)
    return cells


def _write_mat(run: RunData, out: Path) -> Path:
    from scipy.io import savemat

    meta = metadata(run)
    variables: dict[str, Any] = {matlab_name(n): np.asarray(v, dtype=np.float64) for n, v in run.signals.items()}
    units = {matlab_name(n): unit_of(n) for n in run.signals}
    names = {matlab_name(n): n for n in run.signals}
    variables["events"] = {c: (np.asarray(run.events[c], dtype=np.float64) if c in ("cycle", "time_s")
                               else _cells(run.events[c])) for c in _EVENT_COLUMNS}
    if run.frequency:  # identification.frf.motor_velocity... -> frf.frf_motor_velocity...
        fields = {n: matlab_name(n.removeprefix("identification.")) for n in run.frequency}
        variables["frf"] = {fields[n]: np.asarray(v, dtype=np.float64) for n, v in run.frequency.items()}
        units["frf"] = {fields[n]: unit_of(n) for n in run.frequency}
    variables["units"] = units
    variables["channels"] = names  # Matlab name -> the recording's channel name
    variables["run"] = {k: v for k, v in meta.items() if k != "units"}
    savemat(out, variables, oned_as="column", long_field_names=True, do_compression=True)
    return out
