"""Load for stress runs of the suite: what a busy shared machine does to us.

    python benchmarks/load.py &  bash .ci/run;  kill %1

It starts one normal-priority spinner (`--spinners N` for more: `--spinners $(nproc)` keeps
every core busy), and one SCHED_FIFO 99 process (root; skipped with a
note otherwise) that takes a core for `--stall-s` (default 0.12 s) every 0.5 s, on the two
cores in turn: what hypervisor steal looks like to a guest, and what stalled a real-time
loop in CI. Nothing is measured or asserted; the suite must pass under it.
"""

from __future__ import annotations

import argparse
import ctypes
import multiprocessing as mp
import os
import signal
import sys
import time

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """A load process must not outlive `load.py`, however that ends (kill, timeout)."""
    ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def spin() -> None:
    _die_with_parent()
    while True:
        pass


def stall(stall_s: float) -> None:
    _die_with_parent()
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(99))
    cores = sorted(os.sched_getaffinity(0))
    while True:
        os.sched_setaffinity(0, {cores[int(time.monotonic() * 2) % len(cores)]})
        end = time.monotonic() + stall_s
        while time.monotonic() < end:
            pass
        time.sleep(max(0.0, 0.5 - stall_s))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stall-s", type=float, default=0.12)
    parser.add_argument("--spinners", type=int, default=1,
                        help="normal-priority spinners (default 1; one per core: --spinners $(nproc))")
    args = parser.parse_args()
    if not 1 <= args.spinners <= 64:
        parser.error(f"--spinners {args.spinners}: allowed 1 to 64 processes")
    if not 0.0 < args.stall_s <= 0.5:  # NaN fails this too
        parser.error(f"--stall-s {args.stall_s}: allowed 0 < seconds <= 0.5 (a stall every 0.5 s)")
    workers = [mp.Process(target=spin, daemon=True) for _ in range(args.spinners)]
    if os.geteuid() == 0:
        workers.append(mp.Process(target=stall, args=(args.stall_s,), daemon=True))
    else:
        print("load: not root, no SCHED_FIFO stalls (the spinner only)", file=sys.stderr)
    for worker in workers:
        worker.start()
    try:
        for worker in workers:
            worker.join()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
