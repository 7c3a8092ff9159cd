"""The presets, rigs and models that ship with motionbench, read through importlib.resources.

In a built wheel they are package data under `runtime/presets_data/` (setup.py maps the
repository's `presets/` folder there); in a checkout or an editable install that folder is
absent and the checkout's `presets/` is used. A wheel is installed unpacked, so the data is a
real folder on disk and `Path` code (globs, `is_file`) works on it.
"""

from __future__ import annotations

import shutil
from importlib import resources
from pathlib import Path

PACKAGE_DATA = "presets_data"  # the package name's last part, in setup.py too
_CHECKOUT_PRESETS = Path(__file__).resolve().parents[2] / "presets"
_DATA_SUFFIXES = (".yaml", ".yml", ".md")


def shipped_presets() -> Path:
    """The presets folder that came with this installation."""
    packaged = resources.files("runtime").joinpath(PACKAGE_DATA)
    if packaged.is_dir():
        return Path(str(packaged))
    return _CHECKOUT_PRESETS


def shipped_files(root: Path | None = None) -> list[Path]:
    """Every preset, rig, model (and demo) file, relative to the shipped folder."""
    root = root or shipped_presets()
    return sorted(p.relative_to(root) for p in root.rglob("*")
                  if p.is_file() and p.suffix in _DATA_SUFFIXES and not any(part.startswith((".", "__"))
                                                                             for part in p.relative_to(root).parts))


def copy_presets(folder: Path) -> tuple[list[Path], list[Path]]:
    """Copy the shipped files into `folder` (created), keeping any file already there.

    Returns (copied, kept). Raises:
        ConfigError: `folder` is a file.
    """
    from runtime.errors import ConfigError

    if folder.exists() and not folder.is_dir():
        raise ConfigError([f"--copy {folder}: a file, not a folder"])
    root = shipped_presets()
    copied, kept = [], []
    for relative in shipped_files(root):
        target = folder / relative
        if target.exists():
            kept.append(target)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(root / relative, target)
        copied.append(target)
    return copied, kept
