"""What a console sees of a run, decimated: the latest signals, loop timing, tunables.

The forwarder hands every drained block of rows and events to `LiveStatus` (in its
drain thread); the server's `status` reply carries `LiveStatus.as_status()`. A console
polling status at ~10-20 Hz thus reads a few numbers per poll: the full-rate data
goes to rerun from the runtime, never through the socket.

Stdlib and numpy only; no rerun, no textual.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from typing import Any

import numpy as np

from runtime.channels import INDEX
from runtime.config.load import Experiment, get_path
from runtime.envelope import Envelope
from runtime.telemetry.events import Event

LIVE_CHANNELS: tuple[str, ...] = (
    "time_s",
    "motor.position_rad",
    "motor.velocity_rad_s",
    "motor.torque_cmd_nm",
    "load.position_rad",
    "load.velocity_rad_s",
    "load.torque_cmd_nm",
    "shaft.twist_rad",
    "reference.position_rad",
    "reference.velocity_rad_s",
    "error.velocity_rad_s",
    "controller.torque_nm",
    "bus.ok",
)
"""Channels whose latest value the status carries (the console's plots)."""

TIMING_WINDOW = 5000
"""Cycles of lateness kept for the percentiles (5 s at 1 kHz)."""


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


class LiveStatus:
    """Latest values, lateness percentiles and tunable values of the current run.

    Args:
        experiment: the run's experiment; its tunables and their starting values.
    """

    def __init__(self, experiment: Experiment) -> None:
        self._lock = threading.Lock()
        self._columns = [INDEX[name] for name in LIVE_CHANNELS]
        self._latest: dict[str, float | None] = {}
        self._lateness_us: deque[float] = deque(maxlen=TIMING_WINDOW)
        self._compute_us: deque[float] = deque(maxlen=TIMING_WINDOW)
        self._overruns = 0
        self._rows = 0
        self._envelope = Envelope()  # peak-detect per bucket of run time, for the plots
        preset = experiment.preset
        self._tunable = {path: {"min": b.min, "max": b.max, "value": float(get_path(preset, path))}
                         for path, b in preset.tunable.items()}

    def on_rows(self, rows: np.ndarray) -> None:
        """A block of full-rate rows from the forwarder: keep the last and the timing."""
        last = rows[-1]
        latest = {name: _finite(last[i]) for name, i in zip(LIVE_CHANNELS, self._columns)}
        with self._lock:
            self._latest = latest
            self._lateness_us.extend(rows[:, INDEX["timing.lateness_us"]].tolist())
            self._compute_us.extend(rows[:, INDEX["timing.compute_us"]].tolist())
            self._overruns = int(last[INDEX["timing.overruns"]])
            self._rows += len(rows)
            self._envelope.on_rows(rows)

    def on_events(self, events: list[Event]) -> None:
        """Events from the forwarder: follow parameter changes (applied by the loop)."""
        with self._lock:
            for event in events:
                path = event.data.get("path") if event.kind == "parameter" else None
                if path in self._tunable:
                    self._tunable[path]["value"] = float(event.data["value"])

    def latest(self) -> dict[str, float | None]:
        """The run's latest row of `LIVE_CHANNELS` (the interlock table's live values)."""
        with self._lock:
            return dict(self._latest)

    def as_status(self) -> dict[str, Any]:
        """The `signals`, `timing` and `tunable` fields of the status reply."""
        with self._lock:
            lateness = np.asarray(self._lateness_us)
            compute = np.asarray(self._compute_us)
            timing = {"rows": self._rows, "overruns": self._overruns, "window_cycles": len(lateness),
                      "lateness_p50_us": _percentile(lateness, 50), "lateness_p99_us": _percentile(lateness, 99),
                      "lateness_max_us": _finite(lateness.max()) if len(lateness) else None,
                      "compute_p99_us": _percentile(compute, 99)}
            return {"signals": dict(self._latest), "timing": timing, "envelope": self._envelope.as_status(),
                    "tunable": {path: dict(spec) for path, spec in self._tunable.items()}}


def _percentile(values: np.ndarray, q: float) -> float | None:
    if not len(values):
        return None
    return _finite(float(np.percentile(values, q)))
