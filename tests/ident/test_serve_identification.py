"""An identification started through the server's socket (as the console does) is
estimated in the server process once the run ends; the status reply carries the result."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from runtime.config.model_file import load_model
from runtime.ipc.client import RuntimeClient

pytestmark = [pytest.mark.slow, pytest.mark.rt]

SHORT = {"excitation.period_s": 0.256, "excitation.periods": 3, "excitation.transient_periods": 1,
         "excitation.start_s": 0.5, "excitation.f_min_hz": 3.90625, "excitation.realisations": 1, "duration_s": 1.6}


def test_identification_through_the_server(server: RuntimeClient, tmp_path: Path) -> None:
    save = tmp_path / "served.rrd"
    server.call("start", preset="identify-multisine", rig=None, set=SHORT, save=str(save))
    deadline = time.monotonic() + 180  # a readiness wait: the fit and its figure take a minute on a loaded 2-core machine
    while "identification" not in (run := server.call("status").get("run", {})):
        assert time.monotonic() < deadline, repr({k: v for k, v in run.items() if k != "save"})[:2000]
        server.call("heartbeat", client="test")
        time.sleep(0.1)
    section = run["identification"]
    assert "error" not in section, section
    assert section["model_file"] == str(tmp_path / "served.model.yaml")
    model = load_model(section["model_file"])
    assert model.model_7.w_n_rad_s == pytest.approx(263.0, rel=0.02)  # the server's rig: sim-paper
    assert Path(section["figure"]).exists() and section.get("recorded") is True
