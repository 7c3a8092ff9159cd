"""The command line of recordings as data: `export`, `report`, `compare` (issue 15).

runtime/cli.py adds these subcommands with `add_commands` and hands them to `dispatch`.
A bad recording (missing, truncated, not an .rrd) or a bad option is one line on stderr
and exit 2, like every refused start.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from runtime.errors import RecordingError

COMMANDS = ("export", "report", "compare")


def add_commands(sub: argparse._SubParsersAction) -> None:
    export = sub.add_parser("export", help="a recording as CSV, Parquet or a Matlab .mat file")
    export.add_argument("recording", type=Path, metavar="RUN.rrd")
    export.add_argument("--to", action="append", default=[], metavar="FORMAT|S", dest="to",
                        help="the format: csv, parquet or mat (default: from --out's suffix, else csv); "
                             "given a number, the end of the time window in seconds")
    export.add_argument("--out", type=Path, metavar="PATH", help="the file (or folder) to write; "
                        "default: next to the recording")
    export.add_argument("--channels", nargs="+", action="extend", default=[], metavar="GLOB",
                        help="only these channels, e.g. 'motor.*' shaft.twist_rad (default: all)")
    export.add_argument("--from", type=float, dest="from_s", metavar="S", help="start of the time window [s]")
    report = sub.add_parser("report", help="a self-contained HTML lab report of one or more recordings")
    report.add_argument("recordings", type=Path, nargs="+", metavar="RUN.rrd")
    report.add_argument("--out", type=Path, default=Path("report.html"), metavar="FILE.html")
    report.add_argument("--pdf", type=Path, metavar="FILE.pdf", help="also print the page to PDF (needs chromium)")
    compare = sub.add_parser("compare", help="two recordings overlaid in one rerun viewer")
    compare.add_argument("recordings", type=Path, nargs=2, metavar="RUN.rrd")
    compare.add_argument("--save", type=Path, metavar="FILE.rrd",
                         help="write the combined recording here (default: a temporary file)")
    compare.add_argument("--no-viewer", action="store_true", help="write the combined recording, open nothing")


def dispatch(args: argparse.Namespace) -> int:
    """Run one of COMMANDS; a RecordingError is one line and exit 2."""
    try:
        if args.command == "export":
            return _export(args)
        if args.command == "report":
            return _report(args)
        return _compare(args)
    except RecordingError as exc:
        print(f"motionbench {args.command}: {exc}", file=sys.stderr)
        return 2


def split_to(values: list[str]) -> tuple[str | None, float | None]:
    """`--to` is the format (a name) or the window's end (a number); each at most once."""
    formats = [v for v in values if not _is_number(v)]
    ends = [float(v) for v in values if _is_number(v)]
    if len(formats) > 1 or len(ends) > 1:
        raise RecordingError(f"--to {' --to '.join(values)}: give one format and at most one end time")
    return (formats[0] if formats else None), (ends[0] if ends else None)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _export(args: argparse.Namespace) -> int:
    from runtime.export import export_recording

    fmt, to_s = split_to(args.to)
    written = export_recording(args.recording, fmt, args.out, tuple(args.channels), args.from_s, to_s)
    for path in written:
        print(path)
    return 0


def _report(args: argparse.Namespace) -> int:
    from runtime.report import write_report

    out = write_report(args.recordings, args.out, pdf=args.pdf)
    for path in out:
        print(path)
    return 0


def _compare(args: argparse.Namespace) -> int:
    from runtime.telemetry.compare import compare

    return compare(args.recordings[0], args.recordings[1], args.save, open_viewer=not args.no_viewer)
