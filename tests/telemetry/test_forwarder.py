"""Forwarder: real rings, real rerun files read back with rerun's own RrdReader."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import subprocess
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from runtime.telemetry.blueprint import default_blueprint, plot_channels
from runtime.telemetry.events import Event, EventRing
from runtime.telemetry.entities import entity_path
from runtime.telemetry.forwarder import Forwarder, ForwarderConfig
from runtime.telemetry.readback import blueprint_views, read_recording
from runtime.telemetry.ring import SignalRing
from tests.telemetry.viewer import free_port, rerun_cli, stand_in_viewer

SCALARS = [
    "motor.position_rad", "motor.velocity_rad_s", "motor.torque_cmd_nm", "motor.torque_nm",
    "load.position_rad", "load.velocity_rad_s", "load.torque_cmd_nm", "load.torque_nm",
    "shaft.twist_rad", "reference.position_rad", "reference.velocity_rad_s",
    "controller.p_nm", "controller.i_nm", "controller.ff_nm", "estimator.velocity_rad_s",
    "safety.state", "safety.margin_rad_s", "timing.lateness_us", "timing.compute_us",
    "timing.period_us", "plant.friction_nm", "plant.disturbance_nm",
]
CHANNELS = ("cycle", "time_s", *SCALARS)  # 24 channels
PERIOD_S = 1e-4
PROPERTIES = {
    "preset": {"name": "step_1rad", "yaml": "kind: step\namplitude_rad: 1.0\n# é ✓\n"},
    "rig": {"name": "sim", "period_s": "0.0001"},
    "code": {"version": "0.1.0", "commit": "abc123"},
    "parameters": {"controller.kp": "2.0", "controller.ki": "15"},
}
EVENTS = [
    Event(0, 0.0, "start", "run started", {"preset": "step_1rad"}),
    Event(1200, 0.12, "parameter", "kp 1.5 -> 2.0", {"name": "kp", "old": 1.5, "new": 2.0}),
    Event(3000, 0.3, "trip", "overspeed", {"value": 312.0}),
    Event(3001, 0.3001, "fault", "drive 2: 0x7500", {"code": 29952}),
    Event(4000, 0.4, "reset", "", {}),
    Event(4999, 0.4999, "stop", "done", {}),
]
LEVELS = {"trip": "WARN", "fault": "WARN"}


def make_rows(n: int, channels=CHANNELS, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    rows = rng.standard_normal((n, len(channels))) * 10.0 ** rng.integers(-6, 6, size=(n, len(channels)))
    rows[:, 0] = np.arange(n)
    if "time_s" in channels:
        rows[:, channels.index("time_s")] = np.arange(n) * PERIOD_S
    # values that a lossy path would not keep: signed zero, subnormal, extremes, NaN, infinities
    specials = [-0.0, 5e-324, 1.7976931348623157e308, -2.2250738585072014e-308, np.nan, np.inf, -np.inf, 1 / 3]
    for k, v in enumerate(specials[:len(channels) - 2]):
        rows[10 + k, 2 + k] = v
    return rows


def push_all(ring: SignalRing, rows: np.ndarray, events: EventRing | None = None, evs=()) -> int:
    """The loop's side: fill the reused row, push, block and retry while the ring is full."""
    row = ring.new_row()
    by_cycle = {e.cycle: e for e in evs}
    full = 0
    for values in rows.tolist():
        for k, v in enumerate(values):
            row[k] = v
        while not ring.push(row):
            full += 1
            time.sleep(0.0005)
        if int(values[0]) in by_cycle:
            assert events.push(by_cycle[int(values[0])])
    return full


@pytest.fixture
def rings():
    ring = SignalRing.create(CHANNELS, 1024)
    events = EventRing.create(64)
    yield ring, events
    for r in (ring, events):
        r.close()
        r.unlink()


def test_recording_round_trip_is_bit_exact_with_events_properties_and_blueprint(rings, tmp_path):
    ring, events = rings
    path = tmp_path / "run.rrd"
    n = 5000
    rows = make_rows(n)
    config = ForwarderConfig(save_path=path, properties=PROPERTIES, drain_interval_s=0.05)
    fw = Forwarder(ring, events, config, PERIOD_S)
    fw.start()
    full = push_all(ring, rows, events, EVENTS)
    fw.stop()
    assert fw.error is None
    assert (fw.rows_sent, fw.events_sent) == (n, len(EVENTS))
    assert full > 0, "5000 rows through a 1024-row ring should have met back-pressure"

    rec = read_recording(path)
    assert rec.has_footer
    assert rec.application_id == "motionbench" and rec.recording_id == fw.recording_id
    assert np.array_equal(rec.cycles, np.arange(n))
    assert np.allclose(rec.time_s, rows[:, 1], rtol=0, atol=1e-9)  # ns resolution
    assert set(rec.signals) == set(SCALARS)  # the index channels are timelines, not scalars
    for k, ch in enumerate(CHANNELS):
        if ch in ("cycle", "time_s"):
            continue
        assert np.array_equal(rec.signal_cycles[ch], np.arange(n)), ch  # one sample per cycle
        got, want = rec.signals[ch], rows[:, k]
        assert got.dtype == np.float64
        assert np.array_equal(got.view(np.uint64), want.view(np.uint64)), ch  # bit-exact

    assert rec.events == [(e.cycle, LEVELS.get(e.kind, "INFO"), f"{e.kind}: {e.text}" if e.text else e.kind)
                          for e in EVENTS]
    assert [(e.cycle, e.kind, e.text, e.data) for e in rec.event_records] == \
        [(e.cycle, e.kind, e.text, e.data) for e in EVENTS]
    assert [e.time_s for e in rec.event_records] == pytest.approx([e.time_s for e in EVENTS], abs=1e-9)

    for name, values in PROPERTIES.items():
        assert rec.properties[name] == values
    telemetry = rec.properties["telemetry"]
    assert (telemetry["rows_sent"], telemetry["dropped_rows"], telemetry["events_sent"]) == (str(n), "0", "6")

    verify = subprocess.run([rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr

    assert len(RrdReader(path).blueprints()) == 1
    views = {v["name"]: v for v in blueprint_views(path)}
    assert set(views) == {"Velocity", "Position", "Torque", "Shaft twist", "Safety", "Loop timing", "Events"}
    assert views["Velocity"]["contents"] == ["/motor/velocity_rad_s", "/load/velocity_rad_s",
                                             "/reference/velocity_rad_s"]
    assert views["Position"]["contents"] == ["/motor/position_rad", "/load/position_rad", "/reference/position_rad"]
    assert set(views["Torque"]["contents"]) == {"/motor/torque_cmd_nm", "/motor/torque_nm",
                                                "/load/torque_cmd_nm", "/load/torque_nm"}
    assert views["Loop timing"]["contents"] == ["/timing/lateness_us", "/timing/compute_us", "/timing/period_us"]
    assert views["Events"]["class"] == "TextLog" and views["Events"]["origin"] == "/events"


def test_synchronous_drain_once_and_time_from_the_period(tmp_path):
    channels = ("cycle", "motor.velocity_rad_s", "safety.state")  # no time_s channel
    ring = SignalRing.create(channels, 256)
    try:
        path = tmp_path / "sync.rrd"
        fw = Forwarder(ring, None, ForwarderConfig(save_path=path), PERIOD_S)
        rows = make_rows(600, channels)
        assert fw.drain_once() == 0
        sent = 0
        row = ring.new_row()
        for values in rows.tolist():
            for k, v in enumerate(values):
                row[k] = v
            if not ring.push(row):  # the synchronous path: drain when full, then push again
                sent += fw.drain_once()
                assert ring.push(row)
        sent += fw.drain_once()
        assert sent == 600 == fw.rows_sent
        assert fw.drain_once() == 0
        fw.stop()
        rec = read_recording(path)
        assert np.array_equal(rec.cycles, np.arange(600))
        assert np.allclose(rec.time_s, np.arange(600) * PERIOD_S, rtol=0, atol=1e-9)
        assert np.array_equal(rec.signals["motor.velocity_rad_s"].view(np.uint64), rows[:, 1].view(np.uint64))
        assert fw.cpu_time_s > 0
    finally:
        ring.close()
        ring.unlink()


def _forwarder_process(ring_name: str, events_name: str, path: str, ready) -> None:
    """Child: a forwarder process that the test kills with SIGKILL."""
    ring = SignalRing.attach(ring_name)
    events = EventRing.attach(events_name)
    fw = Forwarder(ring, events, ForwarderConfig(save_path=Path(path)), PERIOD_S)
    fw.start()
    ready.set()
    while True:
        time.sleep(1)


def test_a_killed_forwarder_leaves_a_readable_file_missing_only_the_last_instants(rings, tmp_path):
    ring, events = rings
    path = tmp_path / "killed.rrd"
    ctx = mp.get_context("spawn")
    ready = ctx.Event()
    child = ctx.Process(target=_forwarder_process, args=(ring.name, events.name, str(path), ready))
    child.start()
    try:
        assert ready.wait(60)
        row = ring.new_row()
        i = 0
        t_mark = None
        read_at_mark = 0
        while True:  # about 20 k rows/s, like a 20 kHz loop
            for _ in range(20):
                row[0], row[1], row[2] = i, i * PERIOD_S, i * 0.5
                if ring.push(row):
                    i += 1
            time.sleep(0.001)
            if t_mark is None and i >= 5000:
                t_mark, read_at_mark = time.monotonic(), ring.read_count()
            if t_mark is not None and time.monotonic() - t_mark > 0.3:
                break
        os.kill(child.pid, signal.SIGKILL)
        child.join(30)
    finally:
        if child.is_alive():
            child.kill()
    assert child.exitcode == -signal.SIGKILL
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # no footer: a killed writer never writes one
        rec = read_recording(path)
    assert not rec.has_footer
    got = rec.signal_cycles["motor.position_rad"]
    # everything the forwarder had taken 300 ms before the kill is in the file, once
    assert read_at_mark > 2000
    assert np.array_equal(got[:read_at_mark], np.arange(read_at_mark))
    assert np.array_equal(np.unique(got), got)
    assert np.array_equal(rec.signals["motor.position_rad"][:read_at_mark], np.arange(read_at_mark) * 0.5)


def test_viewer_connect_and_disconnect_while_the_file_goes_on(rings, tmp_path):
    ring, events = rings
    received = tmp_path / "viewer.rrd"
    # a headless stand-in for the viewer: a rerun gRPC server saving what it receives
    with stand_in_viewer(received) as url:
        path = tmp_path / "run.rrd"
        fw = Forwarder(ring, events, ForwarderConfig(save_path=path, properties=PROPERTIES), PERIOD_S)
        rows = make_rows(3000)
        push_all(ring, rows[:1000])
        fw.drain_once()
        fw.connect(url)
        assert fw.viewer_connected
        push_all(ring, rows[1000:2000], events, [Event(1500, 0.15, "trip", "overspeed", {})])
        fw.drain_once()
        fw.disconnect_viewer()
        assert not fw.viewer_connected
        push_all(ring, rows[2000:])
        fw.stop()

        rec = read_recording(path)  # the file has the whole run
        assert np.array_equal(rec.cycles, np.arange(3000))
        deadline = time.monotonic() + 20
        while True:  # the viewer side: only what was sent while connected
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    seen = read_recording(received)
                if len(seen.cycles) >= 1000 and seen.events:
                    break
            except (OSError, RuntimeError, ValueError):
                pass
            if time.monotonic() > deadline:
                raise AssertionError("the viewer did not receive the streamed rows")
            time.sleep(0.1)
        assert seen.recording_id == fw.recording_id  # one recording in the viewer
        assert np.array_equal(seen.cycles, np.arange(1000, 2000))
        k = CHANNELS.index("motor.velocity_rad_s")
        assert np.array_equal(seen.signals["motor.velocity_rad_s"].view(np.uint64),
                              rows[1000:2000, k].view(np.uint64))
        assert seen.events == [(1500, "WARN", "trip: overspeed")]
        assert seen.properties["preset"] == PROPERTIES["preset"]


@pytest.mark.slow
def test_a_viewer_that_is_not_there_does_not_hurt_the_file(rings, tmp_path):
    ring, events = rings
    path = tmp_path / "run.rrd"
    url = f"rerun+http://127.0.0.1:{free_port()}/proxy"  # nothing listens there
    fw = Forwarder(ring, events, ForwarderConfig(save_path=path, connect_url=url), PERIOD_S)
    fw.start()
    rows = make_rows(2000)
    push_all(ring, rows)
    fw.stop()
    assert fw.error is None
    rec = read_recording(path)
    assert rec.has_footer
    assert np.array_equal(rec.cycles, np.arange(2000))
    verify = subprocess.run([rerun_cli(), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr


def test_entity_path_maps_dots_to_hierarchy():
    assert entity_path("motor.position_rad") == "motor/position_rad"
    assert entity_path("timing.lateness_us") == "timing/lateness_us"
    assert entity_path("a.b.c_d-e") == "a/b/c_d-e"
    for bad in ("", "motor..x", ".x", "x.", "motor/position", "a b", "motor.pos:x"):
        with pytest.raises(ValueError):
            entity_path(bad)


def test_blueprint_has_only_the_plots_whose_channels_exist():
    plots = plot_channels(("cycle", "time_s", "motor.velocity_rad_s", "load.velocity_rad_s", "timing.lateness_us"))
    assert plots == {"Velocity": ["motor.velocity_rad_s", "load.velocity_rad_s"],
                     "Loop timing": ["timing.lateness_us"]}
    assert plot_channels(("cycle", "time_s")) == {}
    default_blueprint(("cycle", "time_s"))  # just the event log, still a valid blueprint
    default_blueprint(CHANNELS)


def test_a_ring_without_cycle_is_refused():
    ring = SignalRing.create(("time_s", "x"), 8)
    try:
        with pytest.raises(ValueError, match="cycle"):
            Forwarder(ring, None, ForwarderConfig(), PERIOD_S)
    finally:
        ring.close()
        ring.unlink()
