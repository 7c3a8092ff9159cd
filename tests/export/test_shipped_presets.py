"""The shipped presets (package data in a wheel, the checkout's presets/ here),
MOTIONBENCH_PRESETS for a lab's own folder, and `motionbench presets --copy DIR`."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from runtime.config.shipped import copy_presets, shipped_files, shipped_presets

ROOT = Path(__file__).resolve().parents[2]


def test_a_checkout_uses_its_presets_folder() -> None:
    assert shipped_presets() == ROOT / "presets"
    files = {p.as_posix() for p in shipped_files()}
    assert {"velocity-pi.yaml", "rigs/sim-paper.yaml", "models/paper-model7.yaml"} <= files


def test_copy_then_use_the_copy(tmp_path: Path) -> None:
    folder = tmp_path / "lab"
    result = subprocess.run([sys.executable, "-m", "runtime.cli", "presets", "--copy", str(folder)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert {p.relative_to(folder) for p in folder.rglob("*.yaml")} == set(shipped_files())
    (folder / "velocity-pi.yaml").write_text(
        (folder / "velocity-pi.yaml").read_text(encoding="utf-8").replace("name: velocity-pi", "name: my-velocity-pi"),
        encoding="utf-8")
    env = {**os.environ, "MOTIONBENCH_PRESETS": str(folder)}
    listed = subprocess.run([sys.executable, "-m", "runtime.cli", "presets"], capture_output=True, text=True,
                            timeout=120, env=env)
    assert listed.returncode == 0 and "my-velocity-pi" in listed.stdout, listed.stderr
    copied, kept = copy_presets(folder)  # a second copy keeps the edited file
    assert copied == [] and folder / "velocity-pi.yaml" in kept
    assert "my-velocity-pi" in (folder / "velocity-pi.yaml").read_text(encoding="utf-8")


def test_copy_into_a_file_is_refused(tmp_path: Path) -> None:
    target = tmp_path / "file"
    target.write_text("x", encoding="utf-8")
    result = subprocess.run([sys.executable, "-m", "runtime.cli", "presets", "--copy", str(target)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "a file, not a folder" in result.stderr, result.stderr
