"""The limits a run is supervised under: the rig's hard limits tightened by the preset.

`EffectiveLimits` has exactly the fields of the schema's `Limits` (names, units, types
and defaults are declared once, in runtime/config/schema.py), as a frozen slots
dataclass generated from it: the supervisor reads them every cycle, and a slot reads
several times faster than a pydantic model's field. `EffectiveLimits.of` tightens
each field the preset's `SafetySettings` also names. A preset may only tighten: an upper
bound takes the smaller value, a lower bound (`position_min_rad`) the larger.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

from runtime.config.schema import Limits, SafetySettings

LOWER_BOUNDS = frozenset({"position_min_rad"})
"""Settings that bound from below, so that tightening raises them; every other one bounds from above."""


def _schema_fields() -> list[tuple[str, Any, Any]]:
    """(name, type, dataclass field) of every field of `Limits`, its default included."""
    out = []
    for name, info in Limits.model_fields.items():
        default = dataclasses.field() if info.is_required() else dataclasses.field(default=info.default)
        out.append((name, info.annotation, default))
    return out


_LimitFields = dataclasses.make_dataclass("_LimitFields", _schema_fields(), frozen=True, slots=True, kw_only=True)
_LimitFields.__module__ = __name__


def _tighter(name: str) -> Callable[[Any, Any], Any]:
    return max if name in LOWER_BOUNDS else min


class EffectiveLimits(_LimitFields):  # type: ignore[misc, valid-type]
    """The rig's hard limits tightened by the preset's safety settings (the fields of `Limits`)."""

    __slots__ = ()

    @classmethod
    def of(cls, limits: Limits, settings: SafetySettings | None = None) -> EffectiveLimits:
        """`limits` with each setting the preset gives tightened into it (both inputs are
        validated schema objects, and tightening keeps a value within the rig's bounds)."""
        values = {name: getattr(limits, name) for name in Limits.model_fields}
        if settings is not None:
            for name in SafetySettings.model_fields:
                wanted, hard = getattr(settings, name), values[name]
                if wanted is not None:
                    values[name] = wanted if hard is None else _tighter(name)(wanted, hard)
        return cls(**values)
