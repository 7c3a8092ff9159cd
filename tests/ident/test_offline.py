"""Identification again from a saved recording alone (python -m runtime.ident)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from runtime.headless import run_headless
from runtime.config.model_file import load_model

pytestmark = pytest.mark.slow
SHORT = ("excitation.periods=3", "excitation.period_s=1.024", "excitation.f_min_hz=0.9765625",
         "excitation.realisations=1", "duration_s=6.0")


def test_offline_identification_reproduces_the_runs(tmp_path: Path) -> None:
    save = tmp_path / "run.rrd"
    code, summary = run_headless("identify-multisine", rig="sim-paper", overrides=SHORT, save=save,
                                 summary_path=tmp_path / "run.json", as_fast_as_possible=True)
    assert code == 0
    size = save.stat().st_size
    result = subprocess.run([sys.executable, "-m", "runtime.ident", str(save)], capture_output=True, text=True,
                            check=True, cwd=tmp_path)
    offline = json.loads(result.stdout)
    assert offline["model_file"] == str(tmp_path / "run.model.yaml")
    assert save.stat().st_size == size  # the recording is read, never rewritten
    for name, p in summary["identification"]["model_7"].items():
        assert offline["model_7"][name]["value"] == pytest.approx(p["value"], rel=1e-9), name
    assert load_model(tmp_path / "run.model.yaml").model_7.w_n_rad_s == pytest.approx(263.0, rel=0.02)


def test_a_recording_without_an_identification_preset_is_refused(tmp_path: Path) -> None:
    save = tmp_path / "v.rrd"
    run_headless("velocity-pi", save=save, overrides=("duration_s=0.2",), as_fast_as_possible=True)
    result = subprocess.run([sys.executable, "-m", "runtime.ident", str(save)], capture_output=True, text=True)
    assert result.returncode == 1
    assert "velocity-pi is not an identification preset" in result.stderr
