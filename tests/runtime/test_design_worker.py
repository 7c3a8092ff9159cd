"""The design worker (runtime/worker.py): the server's CPU-heavy work (the Tune preview's
analyses, an ended run's summary) runs in a process of its own, so it never holds the
GIL of the server's event loop, which answers the console's heartbeat."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from runtime.config.load import read_experiment
from runtime.design.preview import preview
from runtime.errors import CommandRefused
from runtime.rowstore import RowStore
from runtime.worker import WORKER_NICE, DesignWorker, rows_for_another_process


def _pid_and_nice() -> tuple[int, int]:
    return os.getpid(), os.getpriority(os.PRIO_PROCESS, 0)


@pytest.fixture
def worker():  # noqa: ANN201
    w = DesignWorker()
    yield w
    w.close()


def test_jobs_run_in_another_process_at_the_workers_nice(worker: DesignWorker) -> None:
    pid, nice = worker.submit(_pid_and_nice).result(300)
    assert pid != os.getpid()
    assert nice == WORKER_NICE


def test_the_preview_in_the_worker_is_the_preview_in_process(worker: DesignWorker) -> None:
    exp = read_experiment("position-cascade")
    current = {"controller.position.kp": 15.0, "controller.velocity.kp": 0.04, "controller.velocity.ki": 0.3}
    there = worker.preview(exp, current, "controller.position.kp", 20.0, timeout_s=300)
    here = preview(exp, current, "controller.position.kp", 20.0)
    assert there["unstable"] == here["unstable"]
    for key in ("stable", "covered"):
        assert there["proposed"][key] == here["proposed"][key]
    for key in ("phase_margin_deg", "gain_margin_db", "sensitivity_peak"):
        assert there["proposed"][key] == pytest.approx(here["proposed"][key])


def test_a_preview_refusal_comes_back_as_the_refusal(worker: DesignWorker) -> None:
    exp = read_experiment("position-cascade")
    with pytest.raises(CommandRefused, match="not tunable in position-cascade"):
        worker.preview(exp, {}, "controller.position.ki_nonexistent", 1.0, timeout_s=300)


def test_a_worker_that_died_is_replaced(worker: DesignWorker) -> None:
    first, _ = worker.submit(_pid_and_nice).result(300)
    os.kill(first, signal.SIGKILL)  # the OOM killer, or a student's kill
    answers = []
    for _ in range(3):  # the job in flight when it died fails; the next one gets a new worker
        try:
            answers.append(worker.submit(_pid_and_nice).result(300)[0])
        except Exception:  # noqa: BLE001, S112 - BrokenProcessPool while the death is noticed
            continue
    assert answers and answers[-1] != first


def test_the_worker_reads_the_run_rows_of_the_server_through_proc() -> None:
    store = RowStore(("cycle", "x"))
    block = np.column_stack([np.arange(5.0), np.linspace(0, 1, 5)])
    store.append(block)
    path, rows, channels = store.shared_path()
    assert str(path).startswith(f"/proc/{os.getpid()}/fd/")  # the file is unlinked: no other name
    read = rows_for_another_process(path, rows, channels)
    np.testing.assert_array_equal(read["x"], store.signals()["x"])
    store.close()


SERVER = """
import os, sys
from runtime.worker import DesignWorker
worker = DesignWorker()
print(worker.submit(os.getpid).result(300), flush=True)
sys.stdin.read()  # until the test kills this process
"""


def test_the_worker_ends_when_its_server_is_killed() -> None:
    """A SIGKILLed server never closes the worker's job queue: the worker watches the
    server itself (found in CI: a worker alive 14 minutes after its server's SIGKILL)."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    server = subprocess.Popen([sys.executable, "-c", SERVER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True, env=env)
    worker_pid = None
    try:
        worker_pid = int(server.stdout.readline())
        gone = os.pidfd_open(worker_pid)
        os.kill(server.pid, signal.SIGKILL)
        server.wait(30)
        ended = select.select([gone], [], [], 30)[0]  # readable once the worker has exited
        os.close(gone)
        assert ended, f"the design worker (pid {worker_pid}) outlived its killed server"
    finally:
        if server.poll() is None:
            server.kill()
            server.wait(30)
        if worker_pid is not None:
            try:
                os.kill(worker_pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
