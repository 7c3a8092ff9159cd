"""Peak-detect for consoles: the min and max of every cycle per bucket of run time, as an
oscilloscope's peak-detect mode keeps them, so that a console refreshing at 10 Hz shows an
oscillation far faster than that (lab 2's 17 Hz load mode) as a band, not an aliased line.

The forwarder's drain thread feeds every block of full-rate rows (`on_rows`); the status
carries the last `KEPT_BUCKETS` buckets (`as_status`), enough for a console that missed a
poll or two. Numpy only; nothing here runs in the loop.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np

from runtime.channels import INDEX

ENVELOPE_CHANNELS: tuple[str, ...] = (
    "motor.position_rad", "motor.velocity_rad_s", "motor.torque_cmd_nm", "load.position_rad",
    "load.velocity_rad_s", "load.torque_cmd_nm", "shaft.twist_rad", "reference.position_rad",
    "reference.velocity_rad_s", "error.velocity_rad_s", "controller.torque_nm",
)
"""The channels the console plots."""

BUCKET_S = 0.05
"""Run time per bucket: two buckets or more per console column at its 10 Hz refresh."""

KEPT_BUCKETS = 12
"""Buckets the status carries: 0.6 s, several polls' worth."""


class Envelope:
    """Min/max per `BUCKET_S` of run time of every `ENVELOPE_CHANNELS` channel."""

    def __init__(self, bucket_s: float = BUCKET_S, kept: int = KEPT_BUCKETS) -> None:
        self.bucket_s = bucket_s
        self._columns = [INDEX[name] for name in ENVELOPE_CHANNELS]
        self._buckets: deque[tuple[int, np.ndarray, np.ndarray]] = deque(maxlen=kept)

    def on_rows(self, rows: np.ndarray) -> None:
        """A block of rows (time-ordered): fold each into its bucket."""
        index = np.floor(rows[:, INDEX["time_s"]] / self.bucket_s).astype(np.int64)
        values = rows[:, self._columns]
        starts = np.flatnonzero(np.r_[True, index[1:] != index[:-1]])
        with np.errstate(invalid="ignore"):  # a NaN row keeps its NaN out of neither side: fmin/fmax skip it
            lows, highs = np.fmin.reduceat(values, starts, axis=0), np.fmax.reduceat(values, starts, axis=0)
        for bucket, low, high in zip(index[starts].tolist(), lows, highs):
            self._fold(bucket, low, high)

    def _fold(self, bucket: int, low: np.ndarray, high: np.ndarray) -> None:
        if self._buckets and self._buckets[-1][0] == bucket:  # the open bucket grows
            _, old_low, old_high = self._buckets[-1]
            self._buckets[-1] = (bucket, np.fmin(old_low, low), np.fmax(old_high, high))
        elif self._buckets and bucket < self._buckets[-1][0]:  # time went back: a new run
            self._buckets.clear()
            self._buckets.append((bucket, low, high))
        else:
            self._buckets.append((bucket, low, high))

    def as_status(self) -> dict[str, Any]:
        """`{"bucket_s", "buckets": [bucket index...], "min": {channel: [...]}, "max": {...}}`;
        a non-finite min or max is None (JSON has no NaN)."""
        buckets = list(self._buckets)
        out: dict[str, Any] = {"bucket_s": self.bucket_s, "buckets": [b for b, _, _ in buckets], "min": {}, "max": {}}
        for i, name in enumerate(ENVELOPE_CHANNELS):
            out["min"][name] = [_finite(low[i]) for _, low, _ in buckets]
            out["max"][name] = [_finite(high[i]) for _, _, high in buckets]
        return out


def _finite(value: float) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None
