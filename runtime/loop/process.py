"""Entry point of the loop process (started with the 'spawn' method: a fresh
interpreter that imports neither textual nor rerun)."""

from __future__ import annotations

from dataclasses import dataclass
from multiprocessing.connection import Connection

from runtime.config.schema import Rig


@dataclass(frozen=True)
class LoopSpec:
    """Everything the loop process needs, picklable."""

    rig: Rig
    ring_name: str
    events_name: str
    control_name: str
    as_fast_as_possible: bool = False
    realtime: bool = True  # try SCHED_FIFO and friends (ignored when as fast as possible)
    exit_when_idle: bool = False  # headless: one run, then exit
    seed: int | None = None
    cpu: int | None = None


def loop_main(spec: LoopSpec, conn: Connection) -> None:
    """Set up real-time scheduling, attach to the shared memory, run the loop."""
    import signal

    # Ctrl-C in the terminal reaches the whole process group: the parent decides how to
    # stop (a safe stop through a command), the loop must not die mid-cycle.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from runtime.backends import make_backend
    from runtime.loop.control import ControlBlock
    from runtime.loop.cycle import Loop
    from runtime.loop.realtime import best_effort, enter_realtime
    from runtime.telemetry.events import EventRing
    from runtime.telemetry.ring import SignalRing

    ring = SignalRing.attach(spec.ring_name)
    events = EventRing.attach(spec.events_name)
    control = ControlBlock.attach(spec.control_name)
    from runtime.backends.faults import FaultInjector
    from runtime.virtual.launcher import with_virtual_drives

    # the rig's own virtual drives, if it starts them, around the backend; the fault
    # injector outside, costing nothing until a fault is injected
    backend = FaultInjector(with_virtual_drives(make_backend(spec.rig, spec.seed), spec.rig))
    loop = Loop(backend, spec.rig, ring, events, control, conn, spec.as_fast_as_possible, spec.exit_when_idle)
    use_rt = spec.realtime and not spec.as_fast_as_possible
    report = enter_realtime(cpu=spec.cpu) if use_rt else best_effort()
    conn.send(("ready", report.as_dict()))
    try:
        loop.run()
    finally:
        try:
            conn.send(("exited", {}))
        except OSError:  # the server is gone (killed): nobody to tell
            pass
        ring.close()
        events.close()
        control.close()
