"""Checks of a preset's safety settings against its rig's hard limits (DESIGN 7):
an experiment may tighten an interlock, never loosen it, and never set one that the
rig's physics cannot back."""

from __future__ import annotations

from runtime.config.schema import Preset, Rig

# settings that may only be lowered (the fields `rig_limit_problems` in load.py does not already cover)
_AT_MOST = ("following_error_min_rad", "following_error_max_rad")


def safety_problems(preset: Preset, rig: Rig, source: str) -> list[str]:
    """One line per safety setting of `preset` that its rig does not allow."""
    s, limits = preset.safety, rig.limits
    problems = []
    for name in _AT_MOST:
        wanted, hard = getattr(s, name), getattr(limits, name)
        if wanted is not None and wanted > hard:
            problems.append(f"{source}: safety.{name}: {wanted} exceeds the rig's hard limit {hard} ({rig.name})")
    if s.position_min_rad is not None and limits.position_min_rad is not None \
            and s.position_min_rad < limits.position_min_rad:
        problems.append(f"{source}: safety.position_min_rad: {s.position_min_rad} is below the rig's soft limit "
                        f"{limits.position_min_rad} ({rig.name}); allowed: >= {limits.position_min_rad}")
    if s.position_max_rad is not None and limits.position_max_rad is not None \
            and s.position_max_rad > limits.position_max_rad:
        problems.append(f"{source}: safety.position_max_rad: {s.position_max_rad} is above the rig's soft limit "
                        f"{limits.position_max_rad} ({rig.name}); allowed: <= {limits.position_max_rad}")
    low = s.position_min_rad if s.position_min_rad is not None else limits.position_min_rad
    high = s.position_max_rad if s.position_max_rad is not None else limits.position_max_rad
    if low is not None and high is not None and not low < high:
        problems.append(f"{source}: safety.position_min_rad/position_max_rad: the soft limits with the rig's "
                        f"leave no room ([{low}, {high}] rad)")
    return problems
