"""Units of recorded channels, read off their names (`group.quantity_unit`, runtime/channels.py).

SI inside the runtime (rad, rad/s, N*m, s); the loop-timing channels are in microseconds
and the identification's series in dB and degrees, as their names say. A name without a
known suffix (`safety.state`, `bus.ok`, `timing.overruns`, coherence) is dimensionless: "1".
"""

from __future__ import annotations

# longest suffix first: `_rad_s` before `_rad` and `_s`
_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_rad_s2", "rad/s^2"),
    ("_rad_s", "rad/s"),
    ("_rad", "rad"),
    ("_nm", "N*m"),
    ("_us", "us"),
    ("_ms", "ms"),
    ("_hz", "Hz"),
    ("_db", "dB"),
    ("_deg", "deg"),
    ("_s", "s"),
)
DIMENSIONLESS = "1"


def unit_of(channel: str) -> str:
    """The unit of a channel from its name, e.g. "motor.velocity_rad_s" -> "rad/s"."""
    leaf = channel.rsplit(".", 1)[-1]
    for suffix, unit in _SUFFIXES:
        if leaf.endswith(suffix) and len(leaf) > len(suffix):
            return unit
    return DIMENSIONLESS


def header(channel: str) -> str:
    """A CSV column header: `name [unit]`."""
    return f"{channel} [{unit_of(channel)}]"
