"""Two recordings overlaid in one rerun viewer (`motionbench compare A.rrd B.rrd`).

A rerun view shows the entities of one recording: two recordings opened side by side
sit in the viewer's recording list, one shown at a time, so their signals cannot share
a plot. The comparison is therefore one new recording holding both runs, each under its
own root (`/<label>/motor/velocity_rad_s`, with its events under `/<label>/events`), on the
same `cycle` and `time` timelines (both runs start at 0), and a blueprint whose plots are
the default ones (runtime/telemetry/blueprint.py) with both runs' channels in each.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .blueprint import plot_channels
from .dataframe import RunData, load_run
from .entities import CYCLE_TIMELINE, EVENTS_ENTITY, TIME_TIMELINE, entity_path

APPLICATION_ID = "motionbench-compare"


def run_labels(a: Path, b: Path) -> tuple[str, str]:
    """Entity-safe roots for the two runs: their file stems, told apart when equal."""
    clean = [re.sub(r"[^A-Za-z0-9_-]", "_", p.stem) or "run" for p in (a, b)]
    if clean[0] == clean[1]:
        clean = [f"a_{clean[0]}", f"b_{clean[1]}"]
    return clean[0], clean[1]


def compare_blueprint(labels: tuple[str, str], channels: list[str]) -> rrb.Blueprint:
    """The default plots, each with the channels of both runs; both event logs below."""
    plots = [rrb.TimeSeriesView(name=title, origin="/",
                                contents=[f"/{label}/{entity_path(ch)}" for ch in chans for label in labels],
                                plot_legend=rrb.PlotLegend(visible=True))
             for title, chans in plot_channels(channels).items()]
    logs = [rrb.TextLogView(name=f"Events {label}", origin=f"/{label}/{EVENTS_ENTITY}") for label in labels]
    root = rrb.Vertical(rrb.Grid(*plots, grid_columns=2), rrb.Horizontal(*logs), row_shares=[4, 1])
    return rrb.Blueprint(root, rrb.TimePanel(timeline=TIME_TIMELINE), auto_layout=False, auto_views=False)


def _send_run(rec: rr.RecordingStream, label: str, run: RunData) -> None:
    cycles, time_s = run.signals["cycle"], run.signals["time_s"]
    for channel in run.channels:
        values = run.signals[channel]
        keep = ~np.isnan(values)
        rec.send_columns(f"{label}/{entity_path(channel)}",
                         indexes=[rr.TimeColumn(CYCLE_TIMELINE, sequence=cycles[keep]),
                                  rr.TimeColumn(TIME_TIMELINE, duration=time_s[keep])],
                         columns=rr.Scalars.columns(scalars=values[keep]))
    events = run.events
    for i, text in enumerate(events["text"]):
        rec.set_time(CYCLE_TIMELINE, sequence=events["cycle"][i])
        rec.set_time(TIME_TIMELINE, duration=events["time_s"][i])
        rec.log(f"{label}/{EVENTS_ENTITY}", rr.TextLog(text, level=events["level"][i]))
    rec.send_property(label, rr.AnyValues(file=str(run.path), preset=run.preset_name,
                                          recording_id=run.recording_id))


def write_comparison(a: Path, b: Path, out: Path) -> tuple[str, str]:
    """Write the combined recording with its blueprint to `out`; returns the two labels.

    Raises:
        RecordingError: either recording is missing, truncated or not an .rrd.
    """
    runs = (load_run(a), load_run(b))
    labels = run_labels(a, b)
    channels = [c for c in runs[0].channels if c in set(runs[1].channels)]
    rec = rr.RecordingStream(APPLICATION_ID, make_default=False, make_thread_default=False)
    rec.set_sinks(rr.FileSink(str(out)), default_blueprint=compare_blueprint(labels, channels))
    rec.send_recording_name(f"{labels[0]} vs {labels[1]}")
    for label, run in zip(labels, runs, strict=True):
        _send_run(rec, label, run)
    rec.flush(timeout_sec=60.0)
    rec.disconnect()
    return labels


def viewer_command(path: Path) -> list[str]:
    """The command that opens a recording in the rerun viewer installed with the package."""
    return [sys.executable, "-m", "rerun", str(path)]


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def compare(a: Path, b: Path, save: Path | None = None, open_viewer: bool = True) -> int:
    """`motionbench compare`: write the comparison, open it where a viewer can be shown."""
    out = save or a.with_name(f"{a.stem}-vs-{b.stem}.rrd")
    labels = write_comparison(a, b, out)
    print(f"{out}: {labels[0]} and {labels[1]} overlaid")
    command = f"rerun {out}"
    if not open_viewer:
        print(f"open it with: {command}")
    elif not has_display():
        print(f"no display here (DISPLAY, WAYLAND_DISPLAY unset): open it where there is one: {command}")
    else:
        subprocess.Popen(viewer_command(out), start_new_session=True)  # the viewer outlives this command
    return 0
