"""Model files (presets/models/*.yaml): model (7) and the physical two-mass model.

The format of `presets/models/paper-model7.yaml`, which fitted models share so that a
tuning preset can name either: `name`, `source`, `model_7` (the parameters of eq. (7)),
`two_mass` (the fields of a rig's `plant` section), and for fitted models the standard
deviation of every parameter (`uncertainty`) and how it was obtained (`identification`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import yaml
from pydantic import Field

from runtime.config.load import parse_yaml, presets_dir, resolve_path, validate
from runtime.config.yamlread import read_config_file
from runtime.config.schema import PlantParams, Strict
from runtime.errors import ConfigError

Positive = Annotated[float, Field(gt=0)]


class Model7(Strict):
    """Eq. (7): motor torque [N*m] -> motor velocity [rad/s]."""

    K: Positive  # rad/s per N*m, with the anti-resonance/resonance factor w_n^2/w_z^2 (DC gain K w_z^2/w_n^2)
    tau1_s: Positive  # rigid-mode time constant (inertia over viscous friction)
    tau2_s: Annotated[float, Field(ge=0)]  # current-loop lag
    xi_z: Positive  # anti-resonance damping ratio
    w_z_rad_s: Positive  # anti-resonance
    xi_n: Positive  # resonance damping ratio
    w_n_rad_s: Positive  # resonance
    delay_s: Annotated[float, Field(ge=0)]  # dead time, command to torque


class Uncertainty(Strict):
    """One standard deviation of each fitted parameter, in the parameter's unit."""

    model_7: dict[str, float] = Field(default_factory=dict)
    two_mass: dict[str, float] = Field(default_factory=dict)


class ModelFile(Strict):
    name: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")]
    source: Annotated[str, Field(min_length=1, max_length=200)]
    model_7: Model7 | None = None
    two_mass: PlantParams | None = None
    uncertainty: Uncertainty | None = None
    identification: dict[str, str | float | int] = Field(default_factory=dict)


def models_dir() -> Path:
    return presets_dir() / "models"


def load_model(name_or_path: str | Path) -> ModelFile:
    """A model file by path, or by bare name from presets/models/.

    Raises:
        ConfigError: missing file, bad YAML or a field out of its allowed range.
    """
    path = resolve_path(str(name_or_path), models_dir())
    if not path.exists():
        known = ", ".join(sorted(p.stem for p in models_dir().glob("*.yaml")))
        raise ConfigError([f"{path}: no such model file (models in {models_dir()}: {known})"])
    text = read_config_file(path)  # a regular file of bounded size: never a FIFO that blocks
    return validate(ModelFile, parse_yaml(text, str(path)), str(path))


def save_model(model: ModelFile, path: Path, comment: str = "") -> None:
    """Write a model file that `load_model` reads back unchanged."""
    data = model.model_dump(mode="json", exclude_none=True, exclude_defaults=False)
    if "two_mass" in data:  # only the physical fields; flywheels belong to a rig
        data["two_mass"] = {k: v for k, v in data["two_mass"].items() if k not in ("flywheels_kg_m2", "flywheel")}
    header = "".join(f"# {line}\n" for line in comment.splitlines())
    path.write_text(header + yaml.safe_dump(data, sort_keys=False, default_flow_style=False), encoding="utf-8")
