"""`motionbench compare`: one recording holding both runs under their own roots, and a
blueprint whose plots hold the same channel of both; no viewer is shown here, so the
command it would run and the no-display message are what is checked of the opening."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from runtime.telemetry.compare import run_labels, viewer_command
from runtime.telemetry.readback import blueprint_views, read_recording
from tests.export.recordings import motionbench


@pytest.fixture(scope="module")
def comparison(notch_pair, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("compare") / "both.rrd"
    result = motionbench("compare", notch_pair[0][0], notch_pair[1][0], "--save", out, "--no-viewer")
    assert result.returncode == 0, result.stderr
    assert f"open it with: rerun {out}" in result.stdout
    return out


def test_both_runs_sample_for_sample_under_their_roots(comparison: Path, notch_pair) -> None:
    combined = read_recording(comparison)
    for (path, _), label in zip(notch_pair, ("notch", "no-notch"), strict=True):
        original = read_recording(path)
        for channel, values in original.signals.items():
            assert np.array_equal(combined.signals[f"{label}.{channel}"], values, equal_nan=True), channel
            assert np.array_equal(combined.signal_cycles[f"{label}.{channel}"], original.signal_cycles[channel])
    assert combined.properties["notch"]["preset"] == "notch-prefilter"


def test_the_blueprint_overlays_the_same_channel_of_both(comparison: Path) -> None:
    views = {v["name"]: v for v in blueprint_views(comparison) if "name" in v}
    assert views["Velocity"]["contents"][:2] == ["/notch/motor/velocity_rad_s", "/no-notch/motor/velocity_rad_s"]
    assert "/no-notch/shaft/twist_rad" in views["Shaft twist"]["contents"]
    assert {"Events notch", "Events no-notch"} <= set(views)


def test_the_events_of_both_runs_are_kept(comparison: Path) -> None:
    from rerun.chunk import RrdReader

    store = RrdReader(comparison).stream().collect()
    for label in ("notch", "no-notch"):
        table = store.reader(index="cycle", contents=f"/{label}/events").to_arrow_table()
        texts = [t[0] for t in table.column(f"/{label}/events:TextLog:text").to_pylist() if t]
        assert texts[0].startswith("start: notch-prefilter"), texts


def test_without_a_display_it_says_how_to_open_it(notch_pair, tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = tmp_path / "c.rrd"
    result = subprocess.run([sys.executable, "-m", "runtime.cli", "compare", str(notch_pair[0][0]),
                             str(notch_pair[1][0]), "--save", str(out)], capture_output=True, text=True,
                            timeout=300, env=env)
    assert result.returncode == 0, result.stderr
    assert f"no display here (DISPLAY, WAYLAND_DISPLAY unset): open it where there is one: rerun {out}" in result.stdout
    assert viewer_command(out) == [sys.executable, "-m", "rerun", str(out)]


def test_labels_tell_runs_with_the_same_name_apart() -> None:
    assert run_labels(Path("a/run.rrd"), Path("b/run.rrd")) == ("a_run", "b_run")
    assert run_labels(Path("with notch.rrd"), Path("x.rrd")) == ("with_notch", "x")
