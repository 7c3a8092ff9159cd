"""Recordings as data (issue 15): a run's .rrd as CSV, Parquet or a Matlab file.

* `units` — a channel's unit from its name
* `select` — channels by glob, a time window, the run's properties as metadata
* `writers` — the three formats (one table per kind: signals, events, identification)

The recording is read by `runtime.telemetry.dataframe.load_run` (rerun's dataframe API);
nothing here imports rerun.
"""

from __future__ import annotations

from pathlib import Path

from runtime.errors import RecordingError
from runtime.export.select import select
from runtime.export.writers import FORMATS, write

_SUFFIX_FORMATS = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet", ".mat": "mat"}


def choose_format(fmt: str | None, out: Path | None) -> str:
    """The format asked for, else the one --out's suffix names, else CSV."""
    if fmt is not None:
        if fmt not in FORMATS:
            raise RecordingError(f"--to {fmt}: unknown format (allowed: {', '.join(FORMATS)}, or seconds)")
        return fmt
    if out is not None and out.suffix in _SUFFIX_FORMATS:
        return _SUFFIX_FORMATS[out.suffix]
    return "csv"


def export_recording(rrd: Path, fmt: str | None = None, out: Path | None = None, globs: tuple[str, ...] = (),
                     from_s: float | None = None, to_s: float | None = None) -> list[Path]:
    """Export one recording; returns the files written.

    Raises:
        RecordingError: a bad recording, no matching channel, an empty window, a bad format.
    """
    from runtime.telemetry.dataframe import load_run

    fmt = choose_format(fmt, out)
    out = out if out is not None else rrd.with_suffix("." + fmt)
    if out.is_dir():
        out = out / (rrd.stem + "." + fmt)
    if not out.parent.is_dir():
        raise RecordingError(f"--out {out}: the folder {out.parent} does not exist")
    run = select(load_run(rrd), globs, from_s, to_s)
    return write(run, fmt, out)
