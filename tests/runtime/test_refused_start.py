"""A refused command changes nothing (issues 10.3 and 18): the running experiment keeps its
limits, its forwarder and its recording; no file is opened, truncated or deleted by a start
that is refused, and an existing recording is never overwritten."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from runtime.config.load import load_rig
from runtime.errors import CommandRefused
from runtime.experiment import build_chain
from runtime.presets import load_preset
from runtime.loop_host import Runtime
from runtime.telemetry.readback import read_recording

pytestmark = [pytest.mark.slow, pytest.mark.rt]


@pytest.fixture
def runtime() -> Iterator[Runtime]:
    rig, _, _ = load_rig("sim-paper")
    rt = Runtime(rig, realtime=False)
    rt.start()
    try:
        yield rt
    finally:
        rt.close()


def event_kinds(path: Path) -> list[str]:
    return [text.split(":", 1)[0] for _, _, text in read_recording(path).events]


def test_a_start_refused_by_the_loop_keeps_the_running_experiments_limits(runtime: Runtime) -> None:
    # velocity-pi with overspeed 8 rad/s: its step to 10 rad/s at 1 s must trip on 8 rad/s
    own = load_preset("velocity-pi", overrides=("safety.overspeed_rad_s=8", "reference.at_s=1.0", "duration_s=2.0"))
    other = load_preset("position-cascade")
    run = runtime.start_run(own)
    with pytest.raises(CommandRefused, match="cannot start while running"):
        runtime.call("start", other, build_chain(other), timeout_s=30)  # past the server's own check
    in_force = runtime.call("limits")
    assert in_force["preset"] == "velocity-pi" and in_force["limits"]["overspeed_rad_s"] == 8.0
    runtime.wait_run(timeout_s=60)
    trips = run.info["trips"]
    assert trips and trips[0]["interlock"].startswith("overspeed") and trips[0]["threshold"] == 8.0, run.info


def test_two_starts_at_once_one_is_refused_and_the_live_run_keeps_its_recording(runtime: Runtime,
                                                                              tmp_path: Path) -> None:
    slow = load_preset("hinf-mixed", overrides=("duration_s=0.5",))  # its synthesis takes a while
    fast = load_preset("velocity-pi", overrides=("duration_s=0.5",))
    outcomes: dict[str, object] = {}

    def start(name: str, exp, save: Path) -> None:
        try:
            outcomes[name] = runtime.start_run(exp, save)
        except CommandRefused as exc:
            outcomes[name] = exc

    first = threading.Thread(target=start, args=("slow", slow, tmp_path / "slow.rrd"))
    first.start()
    deadline = time.monotonic() + 30
    while not runtime._start_lock.locked() and first.is_alive():  # the slow start is in flight
        assert time.monotonic() < deadline
        time.sleep(0.001)
    start("fast", fast, tmp_path / "fast.rrd")
    first.join(120)
    assert isinstance(outcomes["fast"], CommandRefused), outcomes
    assert "in flight" in str(outcomes["fast"])
    run = outcomes["slow"]
    assert runtime.run is run and runtime.forwarder is run.forwarder
    runtime.wait_run(timeout_s=60)
    assert not (tmp_path / "fast.rrd").exists()
    assert event_kinds(tmp_path / "slow.rrd")[:1] == ["start"] and run.rows.rows > 0


def test_a_refused_start_leaves_the_tripped_runs_recording_whole(runtime: Runtime, tmp_path: Path) -> None:
    save = tmp_path / "trip.rrd"
    run = runtime.start_run(load_preset("velocity-pi", overrides=("duration_s=5",)), save)
    runtime.call("estop", "test")
    runtime.wait_run(timeout_s=60)
    before = save.read_bytes()
    assert "trip" in event_kinds(save)
    # the console names recordings to the second: the same name again, while tripped
    with pytest.raises(CommandRefused, match="tripped"):
        runtime.start_run(load_preset("velocity-pi"), save)
    assert save.read_bytes() == before
    assert run.info["tripped"]


def test_a_start_refused_while_running_touches_no_file(runtime: Runtime, tmp_path: Path) -> None:
    runtime.start_run(load_preset("velocity-pi", overrides=("duration_s=5",)), tmp_path / "live.rrd")
    other = tmp_path / "other.rrd"
    other.write_bytes(b"someone else's file")
    with pytest.raises(CommandRefused, match="still running"):
        runtime.start_run(load_preset("velocity-pi"), other)
    assert other.read_bytes() == b"someone else's file"
    runtime.call("abort")
    runtime.wait_run(timeout_s=60)


def test_an_existing_save_path_is_never_overwritten(runtime: Runtime, tmp_path: Path) -> None:
    save = tmp_path / "run.rrd"
    save.write_bytes(b"an earlier recording")
    run = runtime.start_run(load_preset("velocity-pi", overrides=("duration_s=0.2",)), save)
    runtime.wait_run(timeout_s=60)
    assert save.read_bytes() == b"an earlier recording"
    assert run.save_path == tmp_path / "run-2.rrd"
    assert any("run-2.rrd" in note for note in run.notes), run.notes
    assert event_kinds(run.save_path)[:1] == ["start"]


def test_a_save_folder_that_cannot_be_written_is_refused_before_anything_moves(runtime: Runtime,
                                                                             tmp_path: Path) -> None:
    blocked = tmp_path / "file-not-folder"
    blocked.write_text("x")
    with pytest.raises(CommandRefused, match="cannot create its folder"):
        runtime.start_run(load_preset("velocity-pi"), blocked / "run.rrd")
    assert runtime.run is None and runtime.status()["state"] == "idle"
    assert blocked.read_text() == "x"


def test_a_run_on_another_simulated_plant_is_refused_naming_the_field(runtime: Runtime, tmp_path: Path) -> None:
    # the loop process simulates the plant it was started with: a rig.plant override would
    # move that plant while the summary and the predictions spoke of the other one
    other = load_preset("velocity-pi", overrides=("rig.plant.load_inertia_kg_m2=0.002", "duration_s=0.2"))
    save = tmp_path / "other.rrd"
    with pytest.raises(CommandRefused, match=r"plant\.load_inertia_kg_m2 0\.002 .*rig\.plant override needs a bench"):
        runtime.start_run(other, save)
    assert not save.exists()
    run = runtime.start_run(load_preset("velocity-pi", overrides=("duration_s=0.2",)))  # its own plant still starts
    runtime.wait_run(timeout_s=60)
    assert run.info is not None and not run.info["trips"], run.info
