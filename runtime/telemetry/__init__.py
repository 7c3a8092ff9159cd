"""Telemetry: every signal of every cycle from the loop process to rerun.

* `ring.SignalRing` — lock-free single-writer/single-reader ring of float64 rows in
  shared memory (the loop writes one row per cycle).
* `events.EventRing` — the same for rare, variable-size events (start, trip, ...).
* `forwarder.Forwarder` — drains both rings into a .rrd file and/or a live viewer.
* `entities` — the names a recording is made of (timelines, entity paths).
* `blueprint.default_blueprint` — the layout recordings open on.
* `readback.read_recording` — reads a saved .rrd back (rerun.chunk.RrdReader).

This is the only package that imports rerun, and only `forwarder`, `blueprint` and
`readback` do: `ring` and `events` are imported by the loop process and stay free of
rerun (and of numpy on the writer side). The names below are therefore resolved
lazily, so that `import runtime.telemetry.ring` never pulls rerun in.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .events import Event, EventRing
from .ring import SignalRing

if TYPE_CHECKING:
    from .blueprint import default_blueprint
    from .entities import entity_path
    from .forwarder import Forwarder, ForwarderConfig
    from .readback import Recording, read_recording

_LAZY = {
    "Forwarder": "forwarder",
    "ForwarderConfig": "forwarder",
    "entity_path": "entities",
    "default_blueprint": "blueprint",
    "Recording": "readback",
    "read_recording": "readback",
}

__all__ = ["Event", "EventRing", "SignalRing", *_LAZY]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib import import_module

    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value
