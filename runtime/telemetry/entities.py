"""The names a recording is made of: its timelines, the entity of every channel, the
events' entity, the forwarder's own property. The forwarder writes them, the blueprint
lays them out and the readback finds them again; none of them imports rerun.
"""

from __future__ import annotations

import re

INDEX_CHANNELS = ("cycle", "time_s")  # the timelines, not logged as scalars
CYCLE_TIMELINE = "cycle"
TIME_TIMELINE = "time"
EVENTS_ENTITY = "events"
TELEMETRY_PROPERTY = "telemetry"  # what the forwarder itself records about the run

_PART = re.compile(r"^[A-Za-z0-9_\-]+$")


def entity_path(channel: str) -> str:
    """Entity path of a channel: dots are hierarchy, "motor.position_rad" -> "motor/position_rad"."""
    parts = channel.split(".")
    for part in parts:
        if not _PART.match(part):
            raise ValueError(
                f"channel {channel!r}: every dot-separated part must be letters, digits, '_' or '-'")
    return "/".join(parts)


def channel_name(path: str) -> str:
    """Inverse of `entity_path` (a leading slash is ignored)."""
    return path.strip("/").replace("/", ".")
