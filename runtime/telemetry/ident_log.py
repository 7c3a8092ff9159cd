"""Identification results into a run's recording: FRF with bounds, coherence, fitted
responses and the model, on the run's own recording id.

The forwarder has closed the file when the analysis is done (the loop process knows
nothing of it), so the results go into a second stream with the same application and
recording id, and `rerun rrd merge` folds both into the run's .rrd: one file, one
recording. Entities (series over the sequence timeline `frequency_mhz`, the excited
frequency in millihertz):

    identification/frf/<output>/<input>/{magnitude_db, upper_db, lower_db, phase_deg}
    identification/fit/<structure>/<output>/<input>/{magnitude_db, phase_deg}
    identification/coherence/<output>
    identification/model   (TextDocument, the fitted parameters with their uncertainty; static)

The merged file also carries a blueprint with two tabs, the run's default layout and an
active "Identification" tab; its time panel is on `frequency_mhz` (switch it to `time` for
the run's plots).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from runtime.channels import CHANNELS
from runtime.errors import TelemetryError
from runtime.telemetry.private_files import create_private_file

FREQUENCY_TIMELINE = "frequency_mhz"
ROOT = "identification"


def _name(channel: str) -> str:
    return channel.split(".")[0]  # motor.velocity_rad_s -> motor


def _db(x: np.ndarray) -> np.ndarray:
    return 20 * np.log10(np.maximum(np.abs(x), 1e-12))


def _series(rec: rr.RecordingStream, path: str, index: np.ndarray, values: np.ndarray) -> None:
    keep = np.isfinite(values)
    rec.send_columns(path, indexes=[rr.TimeColumn(FREQUENCY_TIMELINE, sequence=index[keep])],
                     columns=rr.Scalars.columns(scalars=values[keep]))


def _log(rec: rr.RecordingStream, ident: Any, fits: dict[str, np.ndarray]) -> None:
    frf = ident.frf
    index = np.round(frf.frequencies_hz * 1000).astype(np.int64)
    for i, out in enumerate(frf.outputs):
        _series(rec, f"{ROOT}/coherence/{_name(out)}", index, frf.coherence[:, i])
        for j, inp in enumerate(frf.inputs):
            g, radius, base = frf.response[:, i, j], frf.radius[:, i, j], f"{_name(out)}_velocity/{_name(inp)}_torque"
            _series(rec, f"{ROOT}/frf/{base}/magnitude_db", index, _db(g))
            _series(rec, f"{ROOT}/frf/{base}/upper_db", index, _db(np.abs(g) + radius))
            _series(rec, f"{ROOT}/frf/{base}/lower_db", index, _db(np.maximum(np.abs(g) - radius, 1e-12)))
            _series(rec, f"{ROOT}/frf/{base}/phase_deg", index, np.degrees(np.unwrap(np.angle(g))))
            for label, fitted in fits.items():
                structure = "model_7" if "7" in label else "two_mass"
                _series(rec, f"{ROOT}/fit/{structure}/{base}/magnitude_db", index, _db(fitted[:, i, j]))
                _series(rec, f"{ROOT}/fit/{structure}/{base}/phase_deg", index,
                        np.degrees(np.unwrap(np.angle(fitted[:, i, j]))))
    fitted_params = {f.structure: {"params": f.params, "std": f.std, "chi2_reduced": f.chi2_reduced}
                     for f in (ident.model_7, ident.two_mass) if f is not None}
    rec.log(f"{ROOT}/model", rr.TextDocument(json.dumps(fitted_params, indent=2)), static=True)


def identification_blueprint(ident: Any) -> rrb.Blueprint:
    """The run's default layout in a first tab, the identification in a second (active)."""
    from .blueprint import default_blueprint

    frf = ident.frf
    views: list[rrb.View] = []
    for j, inp in enumerate(frf.inputs):
        for i, out in enumerate(frf.outputs):
            base = f"{_name(out)}_velocity/{_name(inp)}_torque"
            views.append(rrb.TimeSeriesView(
                name=f"|G| {_name(inp)} torque -> {_name(out)} velocity [dB]", origin=f"/{ROOT}",
                contents=[f"/{ROOT}/frf/{base}/**", f"/{ROOT}/fit/*/{base}/magnitude_db"],
                plot_legend=rrb.PlotLegend(visible=True)))
    views.append(rrb.TimeSeriesView(name="coherence", origin=f"/{ROOT}/coherence"))
    views.append(rrb.TextDocumentView(name="fitted model", origin=f"/{ROOT}/model"))
    run_layout = default_blueprint(CHANNELS)
    tabs = rrb.Tabs(rrb.Vertical(run_layout.root_container, name="Run"),
                    rrb.Grid(*views, name="Identification"), active_tab=1)
    return rrb.Blueprint(tabs, rrb.TimePanel(timeline=FREQUENCY_TIMELINE), auto_layout=False, auto_views=False)


def log_identification(rrd_path: Path, ident: Any, fits: dict[str, np.ndarray]) -> None:
    """Add the identification to the recording in `rrd_path` (rewritten in place).

    `ident` is a runtime.ident.analysis.Identification (its `frf`, `model_7`, `two_mass`),
    `fits` the fitted models' responses on the FRF's frequencies (ident.figure.fitted_responses):
    the identification computes both, telemetry only records them.

    Raises:
        TelemetryError: the file holds no recording, or the merge failed.
    """
    rrd_path = Path(rrd_path)
    stores = RrdReader(rrd_path).recordings()
    if not stores:
        raise TelemetryError(f"{rrd_path}: no recording to add the identification to")
    store = stores[0]
    part = rrd_path.with_name(rrd_path.name + ".ident.part")
    merged = rrd_path.with_name(rrd_path.name + ".merged.part")
    rec = rr.RecordingStream(store.application_id, recording_id=store.recording_id, make_default=False,
                             make_thread_default=False)
    try:
        create_private_file(part)  # both owner-only, like the recording they end up in
        create_private_file(merged)
        rec.set_sinks(rr.FileSink(str(part)), default_blueprint=identification_blueprint(ident))
        _log(rec, ident, fits)
        rec.flush(timeout_sec=30.0)
        rec.disconnect()
        result = subprocess.run([sys.executable, "-m", "rerun", "rrd", "merge", str(rrd_path), str(part),
                                 "-o", str(merged)], capture_output=True, text=True, timeout=120)
        if result.returncode != 0:
            raise TelemetryError(f"{rrd_path}: rerun rrd merge failed: {result.stderr.strip()[-400:]}")
        os.replace(merged, rrd_path)
    finally:
        part.unlink(missing_ok=True)
        merged.unlink(missing_ok=True)
