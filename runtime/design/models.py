"""The plant a model-based design uses: the `two_mass` section of a model file
(runtime.config.model_file, the format of presets/models/paper-model7.yaml and of the
identification's fitted models), or the rig's own plant."""

from __future__ import annotations

from pathlib import Path

from runtime.config import model_file
from runtime.config.load import presets_dir, resolve_path
from runtime.config.schema import PlantParams, Rig
from runtime.errors import ConfigError


def model_path(name_or_path: str, preset_path: Path | None = None) -> Path:
    """A model file by name (presets/models/NAME.yaml) or path (relative to the preset)."""
    path = resolve_path(name_or_path, presets_dir() / "models")
    if not path.is_absolute() and path.parent != Path(".") and preset_path is not None and not path.exists():
        path = preset_path.parent / path
    return path


def load_plant_params(name_or_path: str, preset_path: Path | None = None) -> PlantParams:
    """The two-mass parameters of a model file (the format: runtime.config.model_file).

    Raises:
        ConfigError: no such file, invalid contents, or no `two_mass` section.
    """
    path = model_path(name_or_path, preset_path)
    model = model_file.load_model(path)
    if model.two_mass is None:
        raise ConfigError([f"{path}: a model file needs a `two_mass` section with the parameters of eq. (1)"])
    return model.two_mass


def design_plant(model: str | None, rig: Rig, preset_path: Path | None = None) -> PlantParams:
    """The plant a design uses: the model file when named, else the rig's own plant. The
    rig's mounted flywheel is kept when the model file names none."""
    if model is None:
        return rig.plant
    return load_plant_params(model, preset_path)
