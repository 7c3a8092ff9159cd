"""A higher priority for the threads that carry the recording to its file.

On a busy machine the forwarder's drain thread and rerun's batcher and file-writer threads
wait for a core behind every other process: at load ~12 on two cores a killed run lost up
to 600 ms of recording that way. Linux schedules each thread on its own and a new thread
inherits its creator's policy, so the threads rerun starts for a stream get the priority
when the stream is made inside `raised_priority()`.

The policy is SCHED_RR at priority 1: above every normal process, below the loop
(SCHED_FIFO 80, runtime/loop/realtime.py), so the recording never delays a cycle; the
threads sleep between drains of a few milliseconds each. Without CAP_SYS_NICE it falls back
to nice -10 (an RLIMIT_NICE allowance), and failing that nothing changes.
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Iterator

RECORDING_RR_PRIORITY = 1
RECORDING_NICE = -10  # ~9x the CPU share of a nice-0 process under contention


def raise_this_thread() -> str:
    """Raise the calling thread as far as allowed; returns what it got ("" for nothing)."""
    try:
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(RECORDING_RR_PRIORITY))  # 0: this thread
        return f"SCHED_RR {RECORDING_RR_PRIORITY}"
    except (OSError, AttributeError):
        pass
    tid = threading.get_native_id()
    try:
        if os.getpriority(os.PRIO_PROCESS, tid) > RECORDING_NICE:
            os.setpriority(os.PRIO_PROCESS, tid, RECORDING_NICE)
        return f"nice {RECORDING_NICE}"
    except OSError:  # EPERM/EACCES: the default share
        return ""


@contextlib.contextmanager
def raised_priority() -> Iterator[str]:
    """The calling thread raised for the block (threads it starts keep it), then back."""
    tid = threading.get_native_id()
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    nice = os.getpriority(os.PRIO_PROCESS, tid)
    raised = raise_this_thread()
    try:
        yield raised
    finally:
        with contextlib.suppress(OSError):  # lowering one's own priority is always allowed
            os.sched_setscheduler(0, policy, param)
            os.setpriority(os.PRIO_PROCESS, tid, nice)
