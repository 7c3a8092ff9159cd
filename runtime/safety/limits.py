"""The limits a run is supervised under: the rig's hard limits tightened by the preset.

`EffectiveLimits` is the schema's `Limits` itself (its fields, units and defaults are
declared once, in runtime/config/schema.py); `EffectiveLimits.of` tightens each field the
preset's `SafetySettings` also names. A preset may only tighten: an upper bound takes the
smaller value, a lower bound (`position_min_rad`) the larger.
"""

from __future__ import annotations

from typing import Any, Callable

from runtime.config.schema import Limits, SafetySettings

LOWER_BOUNDS = frozenset({"position_min_rad"})
"""Settings that bound from below, so that tightening raises them; every other one bounds from above."""


def _tighter(name: str) -> Callable[[Any, Any], Any]:
    return max if name in LOWER_BOUNDS else min


class EffectiveLimits(Limits):
    """The rig's hard limits tightened by the preset's safety settings (same fields as `Limits`)."""

    @classmethod
    def of(cls, limits: Limits, settings: SafetySettings | None = None) -> EffectiveLimits:
        """`limits` with each setting the preset gives tightened into it.

        Both inputs are validated schema objects, and tightening keeps a value within the
        rig's bounds, so the result is built without validating again (cheap at every start
        and every status call)."""
        values = {name: getattr(limits, name) for name in Limits.model_fields}
        if settings is not None:
            for name in SafetySettings.model_fields:
                wanted, hard = getattr(settings, name), values[name]
                if wanted is not None:
                    values[name] = wanted if hard is None else _tighter(name)(wanted, hard)
        return cls.model_construct(**values)
