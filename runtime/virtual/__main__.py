"""`motionbench virtual-drives --ifname IF --rig RIG` (also `python -m runtime.virtual`).

`python -m runtime.virtual` also takes the quirks of drives that are not our own, to test
the master against (runtime.virtual.drive.Quirks): `--complete-access-ignored`,
`--complete-access-refused`, `--watchdog-divider N`, `--divider-read-only`,
`--quick-stop-option N`; and `--poll-cpu N` to spin on CPU N around the time each frame
is due instead of sleeping until it comes (drives_process.Server._poll: 16.5 % of
that core at 1 kHz, measured).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

# One BLAS thread, set before numpy loads OpenBLAS: its worker thread spun ~0.1 s of CPU
# after the plant's start-up algebra (measured per thread), so drives that had answered
# their first status were not yet idle (tests/ethercat/test_polling_drives.py failed in
# CI). The drives' cyclic work is scalar; nothing here wants a second BLAS thread.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from runtime.config.load import load_rig  # noqa: E402 - after the BLAS setting
from runtime.config.schema import Rig
from runtime.errors import BackendError
from runtime.virtual import veth
from runtime.virtual.drive import Quirks
from runtime.virtual.esc import STANDARD_WD_DIVIDER
from runtime.virtual.drives_process import Server, build_line


def run_virtual_drives(ifname: str, rig_name: str, product_code: int | None = None,
                       no_complete_access: bool = False, create_veth: str | None = None,
                       quirks: Quirks | None = None, poll_cpu: int | None = None,
                       parent_pid: int | None = None) -> int:
    """Serve the rig's virtual drives on `ifname` until SIGTERM, SIGINT or `quit`.

    With `create_veth`, the pair create_veth/ifname is made first if missing and removed
    at exit if it was made here.
    """
    rig, path, _ = load_rig(rig_name)
    created = veth.create(create_veth, ifname) if create_veth else False
    try:
        return _serve(ifname, rig, path, product_code, no_complete_access, quirks, poll_cpu, parent_pid)
    finally:
        if created:
            veth.remove(create_veth)


def answer_like_hardware(priority: int = 60) -> str:
    """Run at SCHED_FIFO where allowed: an ESC answers in hardware, whatever else the
    machine does, and SOEM gives a mailbox datagram a few ms before it counts it lost.
    The server sleeps in select between frames, so it takes no core for itself."""
    try:
        if os.sched_getscheduler(0) == os.SCHED_FIFO:
            return f"SCHED_FIFO {os.sched_getparam(0).sched_priority} (inherited)"
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        return f"normal scheduling ({exc.__class__.__name__}: {exc})"
    return f"SCHED_FIFO {priority}"


def _serve(ifname: str, rig: Rig, path: Path, product_code: int | None, no_complete_access: bool,
           quirks: Quirks | None, poll_cpu: int | None, parent_pid: int | None) -> int:
    line = build_line(rig, product_code, False if no_complete_access else None, quirks)
    server = Server(ifname, line, poll_cpu, parent_pid)
    scheduling = answer_like_hardware() + (f", polling on CPU {poll_cpu}" if poll_cpu is not None else "")

    def stop(signum: int, frame: object) -> None:
        server.quit = True

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    print(f"virtual drives of {rig.name} ({path}) on {ifname}: {len(line.drives)} drives, "
          f"control socket {server.path}, {scheduling}", flush=True)
    server.serve()
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="python -m runtime.virtual")
    parser.add_argument("--ifname", required=True)
    parser.add_argument("--rig", required=True)
    parser.add_argument("--product-code", type=lambda text: int(text, 0), default=None)
    parser.add_argument("--no-complete-access", action="store_true")
    parser.add_argument("--create-veth", metavar="MASTER_IF")
    parser.add_argument("--complete-access-ignored", action="store_true",
                        help="acknowledge complete-access downloads and keep nothing")
    parser.add_argument("--watchdog-divider", type=lambda text: int(text, 0), default=STANDARD_WD_DIVIDER,
                        help="0x0400 at power-on (2498: 100 us ticks)")
    parser.add_argument("--complete-access-refused", action="store_true", help="abort complete-access downloads")
    parser.add_argument("--divider-read-only", action="store_true", help="writes to 0x0400 do not take")
    parser.add_argument("--quick-stop-option", type=int, default=2,
                        help="0x605A; 5..8 hold quick stop active")
    parser.add_argument("--poll-cpu", type=int, default=None, help="spin on this CPU instead of sleeping")
    parser.add_argument("--parent-pid", type=int, default=None, help="quit when this process exits")
    a = parser.parse_args()
    given = Quirks(a.complete_access_ignored, a.watchdog_divider, a.divider_read_only, a.quick_stop_option,
                   a.complete_access_refused)
    try:
        sys.exit(run_virtual_drives(a.ifname, a.rig, a.product_code, a.no_complete_access, a.create_veth,
                                    given, a.poll_cpu, a.parent_pid))
    except BackendError as exc:
        sys.exit(f"virtual drives: {exc}")
