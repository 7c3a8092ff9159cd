"""The design worker: one process of its own for the CPU-heavy work the server starts but
must never wait on, the Tune preview's loop analyses and an ended run's summary.

In the server's own process that work held the GIL for seconds (python-control, the
lesson fits). On a loaded machine its normal-priority thread was preempted while holding
the GIL, and the server's SCHED_RR event loop, which answers the console's heartbeat,
waited for it: a status took 0.86 s during a run (the heartbeat's limit is 0.5 s) and
11 s after its end (docs/safety.md, "Operator presence"). In a process of its own the
work has its own GIL, runs at nice `WORKER_NICE`, and the server only awaits a future.

The worker reads a run's rows from the server's row file through /proc (the file is
unlinked: it has no other name), so an hour of rows is not copied through a pipe.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import select
import threading
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Callable

import numpy as np

from runtime.config.load import Experiment
from runtime.errors import CommandRefused

WORKER_NICE = 0
"""The worker's nice value, set absolutely: the share of any normal process. A console or
server thread at the presence fallback's nice -10 must not pass its share on to seconds
of analysis (and a higher nice made a preview take 40 s at load 10)."""


class DesignWorker:
    """A single worker process, started at the first job and again after it died."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pool: ProcessPoolExecutor | None = None
        self._warm_up: Future[Any] | None = None

    def start(self) -> None:
        """Start the worker now and let it import python-control and the summary's modules
        (seconds of CPU; 14 s at load 10), so the first preview or result does not wait.
        Once: a worker already started is left as it is."""
        with self._lock:
            if self._pool is not None:
                return
        self.submit(_preload)

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future[Any]:
        """`fn(*args)` in the worker; `fn` must be a module-level function (it is pickled)."""
        with self._lock:
            if self._pool is None:
                self._pool = _new_pool()
            try:
                return self._pool.submit(fn, *args)
            except BrokenProcessPool:  # the worker died (killed, out of memory): a new one
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = _new_pool()
                return self._pool.submit(fn, *args)

    def warm_up(self, experiment: Experiment) -> None:
        """Analyse a starting run's loop at its starting values, for the newest start only:
        a warm-up not yet begun is dropped for the next one."""
        with self._lock:
            earlier = self._warm_up
        if earlier is not None:
            earlier.cancel()  # only one not yet running is cancelled
        future = self.submit(_warm_up, experiment)
        with self._lock:
            self._warm_up = future

    def preview(self, experiment: Experiment, current: dict[str, float], path: str, value: float,
                timeout_s: float) -> dict[str, Any]:
        """runtime.design.preview.preview in the worker.

        Raises:
            CommandRefused: the preview's own refusals, or none within `timeout_s`.
        """
        future = self.submit(_preview, experiment, current, path, value)
        try:
            return future.result(timeout_s)
        except TimeoutError:
            future.cancel()
            raise CommandRefused(f"analyze: no answer within {timeout_s:g} s (the machine is busy); "
                                 "the value was not applied") from None
        except BrokenProcessPool:
            raise CommandRefused("analyze: the analysis worker died; ask again") from None

    def close(self) -> None:
        with self._lock:
            pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)


def rows_for_another_process(signals_path: Path, rows: int, channels: tuple[str, ...]) -> dict[str, np.ndarray]:
    """A run's columns from its row file (runtime.rowstore.RowStore.shared_path)."""
    if rows == 0:
        return {name: np.zeros(0) for name in channels}
    table = np.memmap(signals_path, dtype=np.float64, mode="r", shape=(rows, len(channels)))
    return {name: table[:, i] for i, name in enumerate(channels)}


class _EndedRun:
    """What runtime.summary.build_summary reads of a run, rebuilt in the worker."""

    def __init__(self, info: dict[str, Any], save_path: Path | None, rows: tuple[Path, int, tuple[str, ...]]) -> None:
        self.info, self.save_path, self._rows = info, save_path, rows

    def signals(self) -> dict[str, np.ndarray]:
        return rows_for_another_process(*self._rows)


def summary_job(experiment: Experiment, info: dict[str, Any], save_path: Path | None,
                rows: tuple[Path, int, tuple[str, ...]], realtime: dict[str, Any]) -> dict[str, Any]:
    """An ended run's summary, as the plain JSON values a status carries (run in the worker)."""
    import json

    from runtime.summary import build_summary

    summary = build_summary(experiment, _EndedRun(info, save_path, rows), realtime)
    return json.loads(json.dumps(summary, default=float))


def _preview(experiment: Experiment, current: dict[str, float], path: str, value: float) -> dict[str, Any]:
    from runtime.design.preview import preview

    return preview(experiment, current, path, value)


def _warm_up(experiment: Experiment) -> None:
    from runtime.design.preview import warm_up

    warm_up(experiment)


def _new_pool() -> ProcessPoolExecutor:
    return ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"), initializer=_set_up_worker,
                               initargs=(os.getpid(),))


def _preload() -> None:
    import runtime.design.preview  # noqa: F401 - python-control, scipy
    import runtime.summary  # noqa: F401


def _set_up_worker(server_pid: int) -> None:
    """The worker's start: its priority, and its end with the server's."""
    try:  # absolute: a parent at nice -10 (the presence fallback) must not pass on its share
        os.setpriority(os.PRIO_PROCESS, 0, WORKER_NICE)
    except OSError:
        pass
    _end_with(server_pid)


def _end_with(server_pid: int) -> None:
    """Exit when the server exits, however it ends.

    A worker waits on its job queue, whose other end a SIGKILLed server (or one the kernel's
    OOM killer took) never closes: it stayed, one more process after each such end (found
    in CI, 14 minutes after its server's). The server's pidfd becomes readable at its exit;
    a thread waits on it without waking."""
    try:
        fd = os.pidfd_open(server_pid)
    except ProcessLookupError:
        os._exit(0)  # the server is gone already
    except OSError:
        return  # no pidfd here (a kernel before 5.3): the worker ends with its queue only

    def wait() -> None:
        select.select([fd], [], [])
        os._exit(0)  # no job's result has anyone to go to

    threading.Thread(target=wait, name="motionbench-worker-watch", daemon=True).start()
