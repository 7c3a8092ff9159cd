"""The runtime's lifecycle around runs: start-up readiness (issue 11.2), the console that
leaves (issue 18: `release_console`), and run rows kept on disk, not in memory (issue 10.5)."""

from __future__ import annotations

import inspect
import time
from pathlib import Path

import numpy as np
import pytest

from runtime.channels import CHANNELS
from runtime.config.load import load_rig
from runtime.errors import MotionbenchError
from runtime.ipc.client import RuntimeClient
from runtime.rowstore import RowStore
from runtime.loop_host import Runtime


def test_startup_waits_long_for_readiness_and_says_what_it_waited_for() -> None:
    assert inspect.signature(Runtime.start).parameters["timeout_s"].default >= 120
    rig, _, _ = load_rig("sim-paper")
    runtime = Runtime(rig, realtime=False)
    with pytest.raises(MotionbenchError, match=r"did not report ready \(interpreter started, .*\) within 0.001 s"):
        runtime.start(timeout_s=0.001)  # a spawned interpreter is never that quick
    assert not runtime.process.is_alive()


def test_run_rows_live_in_a_file_and_come_back_exactly(tmp_path: Path) -> None:
    store = RowStore(CHANNELS)
    rng = np.random.default_rng(1)
    blocks = [rng.normal(size=(n, len(CHANNELS))) for n in (1, 700, 3)]
    for block in blocks:
        store.append(block)
    signals = store.signals()
    rows = np.concatenate(blocks)
    assert store.rows == len(rows)
    for i, name in enumerate(CHANNELS):
        np.testing.assert_array_equal(signals[name], rows[:, i])
    assert isinstance(signals["cycle"].base, np.memmap)  # a view of the file, not a copy in memory
    np.testing.assert_array_equal(store.last_row, rows[-1])


def test_an_empty_store_gives_empty_channels() -> None:
    assert all(len(v) == 0 for v in RowStore(CHANNELS).signals().values())



def wait_run_end(client: RuntimeClient, timeout_s: float = 60.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while not (status := client.call("status")).get("run", {}).get("ended"):
        assert time.monotonic() < deadline, status
        time.sleep(0.05)
    return status


@pytest.mark.slow
@pytest.mark.rt
def test_after_the_console_leaves_later_runs_need_no_heartbeat(served) -> None:
    client, _, sock = served
    with RuntimeClient(sock, timeout_s=10.0) as console:
        console.call("heartbeat", client="console-1")
    # the console is gone: a run started without one goes its whole 2 s (heartbeat timeout 0.5 s)
    deadline = time.monotonic() + 10
    while client.call("status")["live"]["heartbeat_required"]:
        assert time.monotonic() < deadline, "the heartbeat is still required after the console left"
        time.sleep(0.05)
    client.call("start", preset="velocity-pi", set={"duration_s": 2.0})
    status = wait_run_end(client)
    assert status["run"]["tripped"] is False, status["run"]


@pytest.mark.slow
@pytest.mark.rt
def test_a_console_that_leaves_during_a_run_still_trips_it_then_reset_needs_none(served) -> None:
    client, _, sock = served
    console = RuntimeClient(sock, timeout_s=10.0)
    console.connect()
    console.call("heartbeat", client="console-1")
    client.call("start", preset="velocity-pi", set={"duration_s": 30.0})
    console.close()  # the operator is gone while the bench moves: its silence must trip
    status = wait_run_end(client)
    assert status["run"]["tripped"] and status["run"]["trips"][0]["interlock"] == "console_heartbeat", status["run"]
    deadline = time.monotonic() + 20
    while (status := client.call("status"))["live"]["torque_on"]:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    assert status["live"]["heartbeat_required"] == 0.0
    client.call("reset")  # no console needed any more
    deadline = time.monotonic() + 5
    while client.call("status")["state"] != "idle":
        assert time.monotonic() < deadline
        time.sleep(0.05)
