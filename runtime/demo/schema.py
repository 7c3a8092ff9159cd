"""The demo file: a named playlist of presets, validated as strictly as a preset.

A demo never loosens anything: every step is a preset with `--set`-style overrides,
loaded and checked by `runtime.presets.load_preset` exactly as a start is, against the
one rig the demo runs on.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal, Union

from pydantic import Field

from runtime.config.load import _read, parse_yaml, presets_dir, resolve_path, validate
from runtime.config.schema import Strict
from runtime.errors import ConfigError

_Scalar = Union[bool, int, float, str, None]  # an override's value, as `--set` takes it


class DemoStep(Strict):
    """One entry of the playlist: a preset, its overrides, what the audience reads."""

    preset: Annotated[str, Field(min_length=1, max_length=256)]
    set: dict[Annotated[str, Field(min_length=1, max_length=200)], _Scalar] = Field(default_factory=dict)
    caption: Annotated[str, Field(max_length=400)] = ""
    pause_s: Annotated[float, Field(ge=0, le=3600)] = 0.0  # before the next step (at least rest_s)
    repeat: Annotated[int, Field(ge=1, le=100)] = 1  # runs of this step in a row


class DutyLimit(Strict):
    """How long the motors may move per hour, so that they stay cool (the drives'
    I2t protection is the hard limit; this keeps a demo well below it)."""

    moving_s_per_hour: Annotated[float, Field(gt=0, le=3600)]


class Demo(Strict):
    """A playlist: steps in order, repeated `repeat` times or forever."""

    name: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")]
    description: Annotated[str, Field(min_length=1, max_length=200)]
    rig: Annotated[str, Field(min_length=1, max_length=256)] | None = None  # else the steps' own (one rig)
    steps: Annotated[list[DemoStep], Field(min_length=1, max_length=100)]
    repeat: Annotated[int, Field(ge=1, le=10000)] | Literal["forever"] = 1
    rest_s: Annotated[float, Field(ge=0, le=3600)] = 2.0  # between any two runs
    duty: DutyLimit | None = None
    unattended: bool = False  # may run with no console (the rig must allow_unattended)


@dataclass(frozen=True)
class LoadedDemo:
    """A demo with every step's preset read and checked against the demo's rig."""

    demo: Demo
    path: Path
    experiments: tuple  # of runtime.config.load.Experiment, one per step

    @property
    def rig(self):  # the one rig of every step
        return self.experiments[0].rig

    @property
    def rig_path(self) -> Path:
        return self.experiments[0].rig_path


def demos_dir() -> Path:
    return presets_dir() / "demos"


def list_demos() -> list[tuple[Path, str, str]]:
    """(path, name, description or the first problem) of every demo file."""
    found = []
    for path in sorted(demos_dir().glob("*.yaml")):
        try:
            demo = validate(Demo, parse_yaml(_read(path), str(path)), str(path))
            found.append((path, demo.name, demo.description))
        except ConfigError as exc:
            found.append((path, path.stem, f"INVALID: {exc.problems[0]}"))
    return found


def load_demo(name_or_path: str | Path, rig: str | Path | None = None, rounds: int | None = None) -> LoadedDemo:
    """Read a demo and every step's preset (with its overrides) against one rig.

    Args:
        name_or_path: a demo file, or a name under presets/demos/.
        rig: a rig file or name for every step, instead of the demo's or the presets' own.
        rounds: how often to play the list, instead of the demo's `repeat`.

    Raises:
        ConfigError: the demo file, a step's preset or its overrides are not valid, the steps
            need different rigs, or a step is longer than the duty limit allows in an hour.
    """
    from runtime.presets import load_preset  # the full check of a start, for every step

    path = resolve_path(str(name_or_path), demos_dir())
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in demos_dir().glob("*.yaml")))
        raise ConfigError([f"{path}: no such demo (demos in {demos_dir()}: {known or 'none'})"])
    demo = validate(Demo, parse_yaml(_read(path), str(path)), str(path))
    if rounds is not None:
        if not 1 <= rounds <= 10000:
            raise ConfigError([f"{path}: rounds: play the list 1 to 10000 times (got {rounds})"])
        demo = demo.model_copy(update={"repeat": rounds})
    rig_ref = rig if rig is not None else _rig_ref(demo, path)
    experiments, problems = [], []
    for i, step in enumerate(demo.steps):
        overrides = tuple(f"{key}={_as_text(value)}" for key, value in step.set.items())
        try:
            experiments.append(load_preset(_step_preset(step, path), rig_ref, overrides))
        except ConfigError as exc:
            problems += [f"{path}: steps.{i}.preset {step.preset!r}: {line}" for line in exc.problems]
    if problems:
        raise ConfigError(problems)
    problems = _one_rig(demo, path, experiments) + _duty_problems(demo, path, experiments)
    if problems:
        raise ConfigError(problems)
    return LoadedDemo(demo, path, tuple(experiments))


def _rig_ref(demo: Demo, path: Path) -> str | Path | None:
    if demo.rig is None:
        return None
    ref = Path(demo.rig)
    return path.parent / ref if ref.suffix in (".yaml", ".yml") and not ref.is_absolute() else demo.rig


def _step_preset(step: DemoStep, path: Path) -> str | Path:
    # a relative preset file is relative to the demo's folder; a bare name is a preset name
    ref = Path(step.preset)
    return path.parent / ref if ref.suffix in (".yaml", ".yml") and not ref.is_absolute() else step.preset


def _as_text(value: object) -> str:
    # overrides go through the same reader as `--set` (YAML scalars): null, true, numbers
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def _one_rig(demo: Demo, path: Path, experiments: list) -> list[str]:
    rigs = {exp.rig.name for exp in experiments}
    if len(rigs) == 1:
        return []
    per_step = ", ".join(f"steps.{i}: {exp.rig.name}" for i, exp in enumerate(experiments))
    return [f"{path}: steps: a demo runs on one rig, these steps need {len(rigs)} ({per_step}); "
            "give the demo a `rig` field or run it with --rig"]


def _duty_problems(demo: Demo, path: Path, experiments: list) -> list[str]:
    if demo.duty is None:
        return []
    limit = demo.duty.moving_s_per_hour
    return [f"{path}: steps.{i}: runs {exp.preset.duration_s:g} s, more than duty.moving_s_per_hour "
            f"({limit:g} s) allows in any hour" for i, exp in enumerate(experiments)
            if exp.preset.duration_s > limit]
