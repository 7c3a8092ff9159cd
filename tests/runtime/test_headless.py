"""Headless runs end to end: a real loop process on the simulator, a real .rrd read
back with rerun's own tooling, the summary, determinism."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from runtime.channels import CHANNELS, WALL_CLOCK_CHANNELS
from runtime.headless import run_headless
from runtime.telemetry.readback import read_recording

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def velocity_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, dict, Path]:
    out = tmp_path_factory.mktemp("vpi")
    code, summary = run_headless("velocity-pi", save=out / "v.rrd", summary_path=out / "v.json",
                                 as_fast_as_possible=True)
    return code, summary, out


def test_velocity_pi_succeeds_with_summary(velocity_run) -> None:
    code, summary, out = velocity_run
    assert code == 0
    on_disk = json.loads((out / "v.json").read_text())
    for key in ("preset", "rig", "cycles", "duration_s", "tripped", "trips", "metrics", "timing"):
        assert key in on_disk
    assert on_disk["preset"] == "velocity-pi" and on_disk["rig"] == "sim-paper"
    assert not on_disk["tripped"] and on_disk["trips"] == []
    for axis in ("motor", "load"):
        m = on_disk["metrics"][axis]
        assert set(m) == {"rise_time_s", "overshoot_pct", "settling_time_s", "rms_error"}
    assert {"lateness_p50_us", "lateness_p99_us", "lateness_max_us", "overruns", "realtime_mode"} <= set(
        on_disk["timing"])


def test_velocity_pi_behaves_as_a_rigid_pi_loop(velocity_run) -> None:
    """Low-gain collocated PI: the step is followed without oscillation on either side."""
    _, summary, _ = velocity_run
    motor, load = summary["metrics"]["motor"], summary["metrics"]["load"]
    assert 0.005 < motor["rise_time_s"] < 0.2
    assert motor["overshoot_pct"] < 40
    assert motor["settling_time_s"] is not None and motor["settling_time_s"] < 1.0
    assert load["settling_time_s"] is not None  # the load settles too: rigid-body behaviour


def test_load_torque_step_is_rejected_by_integral_action(velocity_run) -> None:
    _, _, out = velocity_run
    rec = read_recording(out / "v.rrd")
    t = rec.time_s
    w = rec.signals["motor.velocity_rad_s"]
    assert np.max(rec.signals["disturbance.torque_nm"]) == pytest.approx(0.05)
    before = w[(t > 1.3) & (t < 1.5)]
    dip = w[(t > 1.5) & (t < 1.8)]
    recovered = w[(t > 2.8) & (t < 3.0)]
    assert np.max(np.abs(dip - np.mean(before))) > 0.1  # the disturbance is seen (it pushes forward)
    assert abs(np.mean(recovered) - 10.0) < 0.05  # and rejected: zero steady-state error


def test_recording_holds_one_sample_per_cycle_of_every_channel(velocity_run) -> None:
    _, summary, out = velocity_run
    rec = read_recording(out / "v.rrd")
    n = summary["cycles"]
    assert n >= 3000
    np.testing.assert_array_equal(rec.cycles, np.arange(n))
    for name in CHANNELS:
        if name in ("cycle", "time_s"):
            continue
        assert len(rec.signals[name]) == n, name


def test_recording_has_events_and_properties(velocity_run) -> None:
    _, _, out = velocity_run
    rec = read_recording(out / "v.rrd")
    texts = [text for _, _, text in rec.events]
    assert "start: velocity-pi on sim-paper" in texts
    assert "stop: duration reached" in texts
    assert rec.properties["preset"]["name"] == "velocity-pi"
    assert "kind: velocity" in rec.properties["preset"]["yaml"]
    assert rec.properties["rig"]["name"] == "sim-paper"
    assert rec.properties["code"]["version"]


def test_rerun_cli_verifies_the_recording(velocity_run) -> None:
    _, _, out = velocity_run
    rerun = Path(sys.executable).with_name("rerun")
    result = subprocess.run([str(rerun), "rrd", "verify", str(out / "v.rrd")], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_position_cascade_reaches_its_targets(tmp_path: Path) -> None:
    code, summary = run_headless("position-cascade", save=tmp_path / "p.rrd", as_fast_as_possible=True)
    assert code == 0
    rec = read_recording(tmp_path / "p.rrd")
    t, pos = rec.time_s, rec.signals["motor.position_rad"]
    ref = rec.signals["reference.position_rad"]
    at_target = (t > 1.4) & (t < 1.6)
    assert np.max(np.abs(pos[at_target] - ref[at_target])) < 0.01
    assert abs(np.max(ref) - ref[0] - 2 * np.pi) < 1e-9
    motor = summary["metrics"]["motor"]
    assert motor["rms_error"] < 0.1 and motor["overshoot_pct"] < 5


def _signals(path: Path) -> dict[str, np.ndarray]:
    rec = read_recording(path)
    return {**rec.signals, "cycle": rec.cycles, "time_s": rec.time_s}


def test_same_preset_and_seed_give_bit_identical_signals(tmp_path: Path) -> None:
    args = dict(rig="sim-paper-real", as_fast_as_possible=True, overrides=("duration_s=1.0",))
    run_headless("velocity-pi", save=tmp_path / "a.rrd", **args)
    run_headless("velocity-pi", save=tmp_path / "b.rrd", **args)
    run_headless("velocity-pi", save=tmp_path / "c.rrd", **args | {"overrides": ("duration_s=1.0", "seed=7")})
    a, b, c = _signals(tmp_path / "a.rrd"), _signals(tmp_path / "b.rrd"), _signals(tmp_path / "c.rrd")
    compared = [n for n in CHANNELS if n not in WALL_CLOCK_CHANNELS]
    for name in compared:
        assert a[name].tobytes() == b[name].tobytes(), name
    assert a["motor.velocity_rad_s"].tobytes() != c["motor.velocity_rad_s"].tobytes()  # the seed matters


def test_cli_bad_preset_exits_nonzero_with_message(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\ndescription: x\nrig: sim-paper\nkind: velocity\nduration_s: -1\n")
    result = subprocess.run([sys.executable, "-m", "runtime", "run", str(bad), "--headless"],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert "nothing started" in result.stderr and "duration_s" in result.stderr and str(bad) in result.stderr
    assert "Traceback" not in result.stderr


def test_cli_check_and_presets() -> None:
    ok = subprocess.run([sys.executable, "-m", "runtime", "check", "velocity-pi"], capture_output=True, text=True)
    assert ok.returncode == 0 and "ok" in ok.stdout
    listed = subprocess.run([sys.executable, "-m", "runtime", "presets"], capture_output=True, text=True)
    assert listed.returncode == 0
    assert "velocity-pi" in listed.stdout and "position-cascade" in listed.stdout
