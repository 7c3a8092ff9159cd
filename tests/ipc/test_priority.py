"""The heartbeat's scheduling (runtime.ipc.priority): SCHED_RR 1 where the machine allows
it, for the calling thread only; what that thread starts runs as a normal thread."""

from __future__ import annotations

import os
import threading

import pytest

from runtime.ipc.priority import HEARTBEAT_NICE, raise_heartbeat_thread

POLICY_MASK = ~os.SCHED_RESET_ON_FORK


def in_thread(work):
    """`work()` in a fresh thread (its scheduling dies with it); its result."""
    out: list = []
    thread = threading.Thread(target=lambda: out.append(work()))
    thread.start()
    thread.join()
    return out[0]


def policy_of(tid: int) -> int:
    return os.sched_getscheduler(tid) & POLICY_MASK


def test_the_heartbeat_thread_is_raised_and_what_it_starts_is_not() -> None:
    def raise_then_start() -> tuple[str, int, int, int]:
        got = raise_heartbeat_thread()
        child = in_thread(lambda: (policy_of(0), os.getpriority(os.PRIO_PROCESS, threading.get_native_id())))
        return got, policy_of(0), *child

    got, policy, child_policy, child_nice = in_thread(raise_then_start)
    if got == "":
        pytest.skip("this machine allows neither SCHED_RR nor nice -10 (no CAP_SYS_NICE, no rlimit)")
    if got == f"nice {HEARTBEAT_NICE}":
        assert policy == os.SCHED_OTHER
        return
    assert got == "SCHED_RR 1" and policy == os.SCHED_RR
    assert child_policy == os.SCHED_OTHER and child_nice == 0  # SCHED_RESET_ON_FORK: a normal thread
    assert policy_of(0) == os.SCHED_OTHER  # the test's own thread was never touched
