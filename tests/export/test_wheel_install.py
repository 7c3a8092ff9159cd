"""The package as a new user gets it: build the sdist and, from it, the wheel; install the
wheel into a fresh venv; from a folder outside the repository run a preset, a rig and an
identification, export and report the recording, and copy the presets to edit them."""

from __future__ import annotations

import os
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

from tests.export.recordings import SHORT_IDENT

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def _run(command: list[str], cwd: Path, env: dict[str, str], timeout_s: float = 900) -> str:
    result = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout_s)
    assert result.returncode == 0, f"{command}\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}"
    return result.stdout + result.stderr


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    """(sdist, wheel, the build's output); the wheel is built from the sdist."""
    dist = tmp_path_factory.mktemp("dist")
    output = _run([sys.executable, "-m", "build", "--outdir", str(dist), str(ROOT)], ROOT, dict(os.environ))
    return next(dist.glob("*.tar.gz")), next(dist.glob("*.whl")), output


@pytest.fixture(scope="module")
def installed(built, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict[str, str]]:
    """(the fresh venv's bin folder, a folder outside the repository, its environment)."""
    venv = tmp_path_factory.mktemp("venv")
    env = {k: v for k, v in os.environ.items() if k not in ("MOTIONBENCH_PRESETS", "PYTHONPATH", "VIRTUAL_ENV")}
    _run([sys.executable, "-m", "venv", str(venv)], venv, env)
    _run([str(venv / "bin" / "pip"), "install", "-q", str(built[1])], venv, env)
    return venv / "bin", tmp_path_factory.mktemp("outside"), env


def test_the_build_ships_presets_license_and_metadata(built) -> None:
    sdist, wheel, output = built
    assert "project.license" not in output and "TOML table" not in output  # the SPDX string, no deprecation
    with tarfile.open(sdist) as tar:
        names = {Path(*Path(n).parts[1:]).as_posix() for n in tar.getnames()}
    assert {"LICENSE", "presets/velocity-pi.yaml", "presets/rigs/sim-paper.yaml",
            "presets/models/paper-model7.yaml"} <= names
    with zipfile.ZipFile(wheel) as whl:
        files = set(whl.namelist())
        metadata = whl.read(next(n for n in files if n.endswith(".dist-info/METADATA"))).decode()
    assert {"runtime/presets_data/velocity-pi.yaml", "runtime/presets_data/rigs/sim-paper-real.yaml",
            "runtime/presets_data/models/paper-model7.yaml", "console/app.tcss"} <= files
    shipped = {p.relative_to(ROOT / "presets").as_posix() for p in (ROOT / "presets").rglob("*.yaml")}
    assert {f"runtime/presets_data/{p}" for p in shipped} <= files  # every preset, rig, model (and demo)
    assert "License-Expression: MIT" in metadata and "Classifier: Topic :: Education" in metadata
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in files)


def test_installed_package_runs_a_preset_a_rig_and_an_identification(installed) -> None:
    bin_dir, outside, env = installed
    mb = str(bin_dir / "motionbench")
    where = _run([str(bin_dir / "python"), "-c", "import runtime.config.load as l; print(l.presets_dir())"],
                 outside, env)
    assert "site-packages" in where and str(ROOT) not in where
    assert "velocity-pi" in _run([mb, "presets"], outside, env)
    _run([mb, "run", "velocity-pi", "--headless", "--as-fast-as-possible", "--set", "duration_s=0.5",
          "--save", "v.rrd"], outside, env)
    _run([mb, "run", "velocity-pi", "--headless", "--as-fast-as-possible", "--rig", "sim-paper-real",
          "--set", "duration_s=0.5"], outside, env)
    ident = [mb, "run", "identify-multisine", "--headless", "--as-fast-as-possible", "--save", "id.rrd"]
    for assignment in SHORT_IDENT:
        ident += ["--set", assignment]
    _run(ident, outside, env)
    assert (outside / "id.model.yaml").is_file() and (outside / "id.fig4.png").is_file()
    _run([mb, "export", "v.rrd", "--to", "mat"], outside, env)
    _run([mb, "report", "v.rrd", "id.rrd", "--out", "report.html"], outside, env)
    assert (outside / "v.mat").is_file() and "Identification: id" in (outside / "report.html").read_text()


def test_installed_package_copies_its_presets_for_editing(installed) -> None:
    bin_dir, outside, env = installed
    mb = str(bin_dir / "motionbench")
    _run([mb, "presets", "--copy", "lab"], outside, env)
    assert (outside / "lab" / "rigs" / "sim-paper.yaml").is_file()
    checked = _run([mb, "check", "velocity-pi"], outside, {**env, "MOTIONBENCH_PRESETS": str(outside / "lab")})
    assert str(outside / "lab" / "velocity-pi.yaml") in checked
