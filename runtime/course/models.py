"""Model files (presets/models/NAME.yaml): the `two_mass` section holds the physical
parameters of eq. (1) (runtime.config.schema.PlantParams), as presets/models/paper-model7.yaml
and the identification's fitted models do. Model-based designs read them here."""

from __future__ import annotations

from pathlib import Path

from runtime.config.load import parse_yaml, presets_dir, resolve_path, validate
from runtime.config.schema import PlantParams, Rig
from runtime.errors import ConfigError


def model_path(name_or_path: str, preset_path: Path | None = None) -> Path:
    """A model file by name (presets/models/NAME.yaml) or path (relative to the preset)."""
    path = resolve_path(name_or_path, presets_dir() / "models")
    if not path.is_absolute() and path.parent != Path(".") and preset_path is not None and not path.exists():
        path = preset_path.parent / path
    return path


def load_model(name_or_path: str, preset_path: Path | None = None) -> PlantParams:
    """The two-mass parameters of a model file.

    Raises:
        ConfigError: no such file, no `two_mass` section, or invalid parameters.
    """
    path = model_path(name_or_path, preset_path)
    if not path.exists():
        known = ", ".join(sorted(p.stem for p in (presets_dir() / "models").glob("*.yaml"))) or "none"
        raise ConfigError([f"{path}: no such model file (models: {known})"])
    data = parse_yaml(path.read_text(encoding="utf-8"), str(path))
    if not isinstance(data, dict) or "two_mass" not in data:
        raise ConfigError([f"{path}: a model file needs a `two_mass` section with the parameters of eq. (1)"])
    return validate(PlantParams, data["two_mass"], f"{path}: two_mass")


def design_plant(model: str | None, rig: Rig, preset_path: Path | None = None) -> PlantParams:
    """The plant a design uses: the model file when named, else the rig's own plant. The
    rig's mounted flywheel is kept when the model file names none."""
    if model is None:
        return rig.plant
    return load_model(model, preset_path)
