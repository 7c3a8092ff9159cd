"""Packaging beyond what pyproject.toml can say: the repository's `presets/` folder (presets,
rigs/, models/ and any other subfolder) ships as package data `runtime.presets_data`, read
through importlib.resources (runtime/config/shipped.py). Everything else is in pyproject.toml."""

from pathlib import Path

from setuptools import find_packages, setup

DATA_PACKAGE = "runtime.presets_data"  # runtime/config/shipped.py: PACKAGE_DATA
PRESETS = Path("presets")


def preset_packages() -> dict[str, str]:
    """Package name -> folder, for presets/ and each of its subfolders."""
    folders = [PRESETS, *sorted(p for p in PRESETS.rglob("*") if p.is_dir()
                                and not any(part.startswith((".", "__")) for part in p.parts))]
    return {".".join([DATA_PACKAGE, *folder.relative_to(PRESETS).parts]): folder.as_posix() for folder in folders}


data_packages = preset_packages()
setup(
    packages=[*find_packages(include=["runtime*", "console*"]), *data_packages],
    package_dir=data_packages,
    package_data={"console": ["*.tcss"], **{name: ["*.yaml", "*.yml", "*.md"] for name in data_packages}},
    include_package_data=False,
)
