"""Drain the signal and event rings into rerun: a .rrd file and/or a live viewer.

Every row of the `SignalRing` is one cycle. The index channels `cycle` and `time_s`
become the timelines `cycle` (sequence) and `time` (duration, rounded to the
nanosecond); every other channel is sent as `rr.Scalars` on `entity_path(channel)`,
one `send_columns` call per channel per drain with all rows available. Events become
`rr.TextLog` on `events` (WARN for trip and fault, INFO otherwise) at their cycle and
time, with their `kind` and `data` (JSON) as extra components.

Sinks. The file and the viewer are two `rr.RecordingStream`s with the same
application and recording id, so the viewer shows one recording and the file never
depends on the viewer:

* `rr.set_sinks` *replaces* the sinks of a stream, and a new `FileSink` on the same
  path truncates the file (rerun 0.41: the file then fails its CRC check), so a
  viewer cannot be added to or removed from a stream that writes the file;
* a `GrpcSink` whose viewer is not there blocks `connect_grpc`/`disconnect` for about
  5 s and makes `flush` fail; on its own stream that never touches the recording.

Data reaches the file through rerun's chunk batcher (tick `ForwarderConfig.flush_tick_s`)
and its file-writer thread. On a busy machine both wait for a core behind every other
process: at load 12 a killed process lost up to 600 ms waiting for the tick alone. So each
drain ends with a blocking `flush` of the file stream (at most every
`file_flush_every_s`, bounded by `flush_timeout_s`): when it returns the rows are in the
file (rerun's FileSink encodes eagerly; `flush_blocking` answers after the write), and
a SIGKILL loses at most the drain interval (<= 50 ms) plus one flush
(tests/telemetry/test_crash_loss.py: under 200 ms at load ~12).
"""

from __future__ import annotations

import contextlib
import json
import logging
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterator

import numpy as np
import rerun as rr
import rerun_bindings

from runtime.errors import TelemetryError

from .entities import CYCLE_TIMELINE, EVENTS_ENTITY, INDEX_CHANNELS, TELEMETRY_PROPERTY, TIME_TIMELINE, entity_path
from .events import WARN_KINDS, Event, EventRing
from .priority import raise_this_thread, raised_priority
from .private_files import create_private_file
from .ring import SignalRing

if TYPE_CHECKING:
    import rerun.blueprint as rrb

log = logging.getLogger(__name__)

DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"


def event_level(kind: str) -> str:
    """TextLog level of an event kind."""
    return "WARN" if kind in WARN_KINDS else "INFO"


def event_text(event: Event) -> str:
    """The text line an event is logged with: "kind: text"."""
    return f"{event.kind}: {event.text}" if event.text else event.kind


@dataclass(frozen=True)
class ForwarderConfig:
    """Where a run's telemetry goes and what the recording says about the run."""

    save_path: Path | None = None  # .rrd written for the whole run
    connect_url: str | None = None  # live viewer to stream to from the start (None: none)
    application_id: str = "motionbench"
    recording_id: str | None = None  # None: a fresh uuid
    # recording properties, e.g. {"preset": {"name": ..., "yaml": ...}, "rig": {...},
    # "code": {"version": ...}, "parameters": {...}}; values are sent as strings
    properties: dict[str, dict[str, str]] = field(default_factory=dict)
    flush_tick_s: float = 0.1  # rerun chunk batcher tick: how old data may get before the file has it
    # crash loss: the file stream is flushed (batcher -> file writer -> the file) at the end
    # of a drain at least this often, waiting at most flush_timeout_s; see the module docstring
    file_flush_every_s: float = 0.05
    flush_timeout_s: float = 0.5
    drain_interval_s: float | None = None  # None: from the ring size and the period, 2..50 ms


class Forwarder:
    """Drains a `SignalRing` and an `EventRing` into rerun, in a thread or synchronously."""

    def __init__(self, ring: SignalRing, events: EventRing | None, config: ForwarderConfig, period_s: float) -> None:
        """`period_s` is the loop period: it sizes the drain interval and gives the time of
        rows when the ring has no `time_s` channel."""
        from .blueprint import default_blueprint

        if "cycle" not in ring.channels:
            raise ValueError("the signal ring needs a 'cycle' channel (the cycle timeline)")
        if not period_s > 0:
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        self._ring = ring
        self._events = events
        self.config = config
        self.period_s = float(period_s)
        self.recording_id = config.recording_id or uuid.uuid4().hex
        chans = ring.channels
        self._cycle_i = chans.index("cycle")
        self._time_i = chans.index("time_s") if "time_s" in chans else None
        self._scalar_i = [i for i, c in enumerate(chans) if c not in INDEX_CHANNELS]
        self._paths = [entity_path(chans[i]) for i in self._scalar_i]
        self.blueprint: rrb.Blueprint = default_blueprint(chans)
        if config.drain_interval_s is not None:
            self.drain_interval_s = float(config.drain_interval_s)
        else:  # a quarter of the ring's span, within 2..50 ms
            self.drain_interval_s = min(0.05, max(0.002, ring.capacity * self.period_s / 4))

        self.rows_sent = 0
        self.events_sent = 0
        self.error: BaseException | None = None  # first exception of a drain, if any
        self.flush_timeouts = 0  # file flushes that did not complete in flush_timeout_s
        self._last_file_flush_s = 0.0
        self._cpu_s = 0.0
        self._lock = threading.Lock()  # one drain at a time; guards the stream list
        self._stop_evt = threading.Event()
        self._thread: threading.Thread | None = None
        self._stopped = False
        self._stop_lock = threading.Lock()  # a second stop() waits until the first has closed the sinks
        self._viewer: rr.RecordingStream | None = None
        self.viewer_url: str | None = None
        self._row_listeners: list[Callable[[np.ndarray], None]] = []
        self._event_listeners: list[Callable[[list[Event]], None]] = []

        self._file: rr.RecordingStream | None = None
        if config.save_path is not None:
            path = Path(config.save_path)
            create_private_file(path)  # 0600 in folders made 0700 (TelemetryError if it cannot be)
            with raised_priority():  # rerun's batcher and file-writer threads keep it (crash loss)
                rec = self._new_stream(rr.ChunkBatcherConfig(flush_tick=config.flush_tick_s))
                try:
                    with _blueprint_storage(config.application_id, self.blueprint) as blueprint:
                        rerun_bindings.set_sinks([rr.FileSink(str(path))], default_blueprint=blueprint,
                                                 recording=rec.to_native())
                except RuntimeError as exc:  # rerun's own error type for a file it cannot create
                    rec.disconnect()
                    raise TelemetryError(f"{path}: cannot write the recording: {exc}") from None
            self._send_properties(rec)
            self._file = rec
        if config.connect_url is not None:
            self.connect(config.connect_url)

    # ----------------------------------------------------------------- streams

    def _new_stream(self, batcher: rr.ChunkBatcherConfig) -> rr.RecordingStream:
        return rr.RecordingStream(
            self.config.application_id,
            recording_id=self.recording_id,
            make_default=False,
            make_thread_default=False,
            batcher_config=batcher,
        )

    def _telemetry_property(self, final: bool) -> dict[str, str]:
        prop = {
            "channels": json.dumps(list(self._ring.channels)),
            "period_s": repr(self.period_s),
            "ring_capacity": str(self._ring.capacity),
        }
        if final:
            prop |= {
                "rows_sent": str(self.rows_sent),
                "events_sent": str(self.events_sent),
                "dropped_rows": str(self._ring.dropped()),
                "dropped_events": str(self._events.dropped() if self._events is not None else 0),
            }
        return prop

    def _send_properties(self, rec: rr.RecordingStream) -> None:
        props = dict(self.config.properties)
        props[TELEMETRY_PROPERTY] = self._telemetry_property(final=False) | props.get(TELEMETRY_PROPERTY, {})
        for name, values in props.items():
            if values:
                rec.send_property(name, _any_values(values))
        preset_name = self.config.properties.get("preset", {}).get("name")
        if preset_name:
            rec.send_recording_name(str(preset_name))

    def _streams(self) -> list[rr.RecordingStream]:
        return [s for s in (self._file, self._viewer) if s is not None]

    def add_listener(self, on_rows: Callable[[np.ndarray], None],
                     on_events: Callable[[list[Event]], None] | None = None) -> None:
        """Also hand every drained block of rows (and list of events) to these callables,
        in the drain thread: the runtime's statistics and status read the ring this way."""
        self._row_listeners.append(on_rows)
        if on_events is not None:
            self._event_listeners.append(on_events)

    # ----------------------------------------------------------------- draining

    def drain_once(self) -> int:
        """Send every row and event available now; returns the number of rows sent."""
        with self._lock:
            t0 = time.thread_time()
            try:
                rows = self._ring.read_available(self._ring.capacity)
                events = self._events.read_available() if self._events is not None else []
                streams = self._streams()
                if len(rows) and streams:
                    self._send_rows(rows, streams)
                if events and streams:
                    self._send_events(events, streams)
                if len(rows) or events:
                    self._flush_file_if_due()
                for on_rows in self._row_listeners if len(rows) else ():
                    on_rows(rows)
                for on_events in self._event_listeners if events else ():
                    on_events(events)
                self.rows_sent += len(rows)
                self.events_sent += len(events)
                return len(rows)
            finally:
                self._cpu_s += time.thread_time() - t0

    def _flush_file_if_due(self) -> None:
        """Push what this drain sent into the file now, not at the batcher's next tick: a
        killed process then loses at most a drain interval plus this flush, under load too
        (the tick and rerun's threads wait behind every busy process; a flush waits for them)."""
        now_s = time.monotonic()
        if self._file is None or now_s - self._last_file_flush_s < self.config.file_flush_every_s:
            return
        self._last_file_flush_s = now_s
        try:
            self._file.flush(timeout_sec=self.config.flush_timeout_s)
        except Exception as exc:  # noqa: BLE001 - a slow disk: the data follows with the next flush
            self.flush_timeouts += 1
            log.warning("recording flush did not complete within %.2f s: %s", self.config.flush_timeout_s, exc)

    def _send_rows(self, rows: np.ndarray, streams: list[rr.RecordingStream]) -> None:
        cycles = rows[:, self._cycle_i].astype(np.int64)
        if self._time_i is not None:
            time_ns = np.rint(rows[:, self._time_i] * 1e9).astype(np.int64)
        else:
            time_ns = np.rint(cycles * (self.period_s * 1e9)).astype(np.int64)
        indexes = [
            rr.TimeColumn(CYCLE_TIMELINE, sequence=cycles),
            rr.TimeColumn(TIME_TIMELINE, duration=time_ns.astype("timedelta64[ns]")),
        ]
        values = np.ascontiguousarray(rows.T[self._scalar_i])  # one contiguous row per channel
        for path, column in zip(self._paths, values):
            scalars = rr.Scalars.columns(scalars=column)
            for rec in streams:
                rec.send_columns(path, indexes=indexes, columns=scalars)

    def _send_events(self, events: list[Event], streams: list[rr.RecordingStream]) -> None:
        indexes = [
            rr.TimeColumn(CYCLE_TIMELINE, sequence=np.array([e.cycle for e in events], dtype=np.int64)),
            rr.TimeColumn(TIME_TIMELINE, duration=np.array(
                [round(e.time_s * 1e9) for e in events], dtype=np.int64).astype("timedelta64[ns]")),
        ]
        columns = [
            *rr.TextLog.columns(text=[event_text(e) for e in events], level=[event_level(e.kind) for e in events]),
            *rr.AnyValues.columns(
                kind=[e.kind for e in events],
                data=[json.dumps(e.data, ensure_ascii=False, default=str) for e in events],
            ),
        ]
        for rec in streams:
            rec.send_columns(EVENTS_ENTITY, indexes=indexes, columns=columns)

    def note(self, event: Event) -> None:
        """Record an event that did not come through the event ring (the ring has one
        writer, the loop): e.g. the server noting that the loop process died."""
        with self._lock:
            streams = self._streams()
            if streams:
                self._send_events([event], streams)
            self.events_sent += 1

    # ----------------------------------------------------------------- thread

    def start(self) -> None:
        """Drain both rings in a background thread every `drain_interval_s`."""
        if self._thread is not None:
            raise RuntimeError("forwarder already started")
        if self._stopped:
            raise RuntimeError("forwarder already stopped")
        self._thread = threading.Thread(target=self._run, name="telemetry-forwarder", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        raise_this_thread()  # drains on time on a busy machine (runtime.telemetry.priority)
        while not self._stop_evt.wait(self.drain_interval_s):
            try:
                self.drain_once()
            except Exception as exc:  # never stop draining: a full ring would stall the loop
                if self.error is None:
                    self.error = exc
                    log.exception("telemetry drain failed; draining goes on")

    def stop(self, timeout_s: float = 30.0) -> None:
        """Drain what is left, flush, and close the sinks: the .rrd is complete after this.

        Idempotent and safe from two threads: a second call returns once the first is done,
        so whoever then frees the rings knows that nothing reads them any more."""
        with self._stop_lock:
            if self._stopped:
                return
            self._stopped = True
            self._stop_evt.set()
            if self._thread is not None:
                self._thread.join()
            try:
                for _ in range(64):  # what the writer left; bounded in case it still writes
                    if self.drain_once() == 0 and (self._events is None or self._events.pending() == 0):
                        break
            finally:
                self.disconnect_viewer()
                self._close_file(timeout_s)

    def _close_file(self, timeout_s: float) -> None:
        rec, self._file = self._file, None
        if rec is None:
            return
        try:
            rec.send_property(TELEMETRY_PROPERTY, _any_values(
                self._telemetry_property(final=True) | self.config.properties.get(TELEMETRY_PROPERTY, {})))
            rec.flush(timeout_sec=timeout_s)
        finally:
            rec.disconnect()  # closes the FileSink, which writes the footer
            rec = None  # our last reference: the stream is an orphan now
            _cleanup_orphans()

    @property
    def cpu_time_s(self) -> float:
        """CPU time spent in drains (Python side, the calling thread); rerun's own
        encoder/writer threads are not included."""
        return self._cpu_s

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # ----------------------------------------------------------------- viewer

    def connect(self, url: str | None = None) -> None:
        """Stream to a live viewer from now on (default URL: the local viewer), while
        the file recording goes on. Blocks about 5 s if no viewer listens at `url`
        (draining is not held up meanwhile)."""
        if self._stopped:
            raise RuntimeError("forwarder stopped")
        self.disconnect_viewer()
        rec = self._new_stream(rr.ChunkBatcherConfig.LOW_LATENCY())
        with _blueprint_storage(self.config.application_id, self.blueprint) as blueprint:
            rerun_bindings.connect_grpc(url or DEFAULT_VIEWER_URL, default_blueprint=blueprint,
                                        recording=rec.to_native())
        self._send_properties(rec)
        with self._lock:
            self._viewer = rec
            self.viewer_url = url or DEFAULT_VIEWER_URL

    def disconnect_viewer(self, timeout_s: float = 2.0) -> None:
        """Stop streaming to the viewer; the file recording is not affected."""
        with self._lock:
            rec, self._viewer = self._viewer, None
            self.viewer_url = None
        if rec is None:
            return
        try:
            rec.flush(timeout_sec=timeout_s)
        except Exception as exc:  # a viewer that went away must not fail the run
            log.warning("viewer flush failed: %s", exc)
        if _disconnect_within(rec, timeout_s):  # a hung stream is left alone: its cleanup would hang too
            rec = None
            _cleanup_orphans()

    @property
    def viewer_connected(self) -> bool:
        return self._viewer is not None


@contextlib.contextmanager
def _blueprint_storage(application_id: str, blueprint: rrb.Blueprint) -> Iterator[object]:
    """The blueprint as a sink takes it (what `rr.set_sinks(default_blueprint=)` builds in
    rerun.blueprint.api.create_in_memory_blueprint), and then the end of the stream that
    encoded it: rerun leaves that stream, with its two threads, alive for every sink set
    up otherwise (one more pair per recording, for good)."""
    stream = rr.RecordingStream._from_native(rerun_bindings.new_blueprint(
        application_id=application_id, make_default=False, make_thread_default=False, default_enabled=True))
    memory = None
    try:
        stream.set_time("blueprint", sequence=0)
        blueprint.to_blueprint()._log_to_stream(stream)
        memory = stream.memory_recording()
        yield memory.storage
    finally:
        stream.disconnect()
        stream = memory = None  # noqa: F841 - the last references: the stream is an orphan now
        _cleanup_orphans()


def _cleanup_orphans() -> None:
    """End the threads of streams nobody holds any more. A RecordingStream made from
    Python is never dropped by rerun on its own (rerun issue #2116): its batcher and sink
    threads live on after `disconnect`, two or more per stream, so a server that records
    run after run would gather threads without end. Once our last reference is gone the
    stream is an orphan, and rerun's cleanup of orphans (what `rr.init` does too) joins them."""
    try:
        rerun_bindings.flush_and_cleanup_orphaned_recordings()
    except Exception as exc:  # an orphaned viewer stream that never connected fails its flush
        log.warning("cleanup of finished rerun streams: %s", exc)


def _disconnect_within(rec: rr.RecordingStream, timeout_s: float) -> bool:
    """rerun's disconnect flushes the gRPC sink without a deadline: to a viewer that holds
    the connection but stopped reading (a frozen process) it never returns. Wait for it
    `timeout_s` in a daemon thread, then leave it behind rather than hang the run's end."""
    closer = threading.Thread(target=rec.disconnect, name="viewer-disconnect", daemon=True)
    closer.start()
    closer.join(timeout_s)
    if closer.is_alive():
        log.warning("the viewer did not take the last data within %g s; its connection is left behind", timeout_s)
        return False
    return True


def _any_values(values: dict[str, object]) -> rr.AnyValues:
    bundle = rr.AnyValues()
    for key, value in values.items():
        bundle.with_component_from_data(str(key), str(value))
    return bundle


__all__ = [
    "DEFAULT_VIEWER_URL",
    "Forwarder",
    "ForwarderConfig",
    "event_level",
    "event_text",
]
