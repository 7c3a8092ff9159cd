"""Headless start-up errors exit 2 with one message (README: "2 with a message on a trip
or an error"), and an injected heartbeat loss starts at its at_s (issues 15 and 18)."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from runtime.headless import run_headless

ROOT = Path(__file__).resolve().parents[2]


def motionbench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "runtime.cli", *args], capture_output=True, text=True,
                          timeout=300, cwd=cwd, env=env)


@pytest.mark.parametrize(("args", "message"), [
    (("--inject", "bogus"), "inject: unknown fault 'bogus'"),
    (("--inject", "encoder_jump:value=nan"), "value must be a finite number"),
    (("--inject", "encoder_jump:colour=red"), "is not one of axis=, value=, at_s=, duration_s="),
    (("--rig", "ethercat-virtual", "--as-fast-as-possible"), "as fast as possible needs a simulated rig"),
    (("--save", "{tmp}"), "is a folder; give a file name"),
    (("--save", "/proc/motionbench-test/run.rrd"), "cannot create its folder"),
    (("--summary", "{tmp}/no/such/folder/s.json"), "no such folder"),
    (("--connect", "bogus://x"), "not a rerun viewer URL"),
    (("--rig", "no-such-rig"), "no such rig file"),
])
def test_a_headless_run_that_cannot_start_exits_2_with_one_message(tmp_path: Path, args: tuple[str, ...],
                                                                   message: str) -> None:
    args = tuple(a.replace("{tmp}", str(tmp_path)) for a in args)
    result = motionbench("run", "velocity-pi", "--headless", "--as-fast-as-possible", "--set", "duration_s=0.2",
                         *args, cwd=tmp_path)
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert message in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert not list(tmp_path.glob("*.rrd"))


def test_a_missing_preset_exits_2(tmp_path: Path) -> None:
    result = motionbench("run", "no-such-preset", "--headless", cwd=tmp_path)
    assert result.returncode == 2 and "no such preset" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.rt
def test_heartbeat_loss_honours_at_s() -> None:
    # at wall-clock pace (as fast as possible has no heartbeat to lose): the loss begins at
    # run time 1.0 s, so nothing may trip before; it used to trip at once (t ~ 0)
    code, summary = run_headless("velocity-pi", overrides=("duration_s=4",), out=io.StringIO(),
                                 injections=("heartbeat_loss:at_s=1.0",))
    assert code == 2 and summary["tripped"], summary
    (trip,) = summary["trips"]
    assert trip["interlock"] == "console_heartbeat"
    assert trip["time_s"] >= 1.0, trip  # and >= 1.0 + heartbeat_timeout_s unless the loop stalled
