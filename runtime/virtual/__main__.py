"""`motionbench virtual-drives --ifname IF --rig RIG` (also `python -m runtime.virtual`)."""

from __future__ import annotations

import argparse
import signal
import sys

from runtime.config.load import load_rig
from runtime.virtual.server import Server, build_line


def run_virtual_drives(ifname: str, rig_name: str, product_code: int | None = None,
                       no_complete_access: bool = False) -> int:
    """Serve the rig's virtual drives on `ifname` until SIGTERM, SIGINT or `quit`."""
    rig, path, _ = load_rig(rig_name)
    line = build_line(rig, product_code, False if no_complete_access else None)
    server = Server(ifname, line)

    def stop(signum: int, frame: object) -> None:
        server.quit = True

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    print(f"virtual drives of {rig.name} ({path}) on {ifname}: {len(line.drives)} drives, "
          f"control socket {server.path}", flush=True)
    server.serve()
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="python -m runtime.virtual")
    parser.add_argument("--ifname", required=True)
    parser.add_argument("--rig", required=True)
    parser.add_argument("--product-code", type=lambda text: int(text, 0), default=None)
    parser.add_argument("--no-complete-access", action="store_true")
    a = parser.parse_args()
    sys.exit(run_virtual_drives(a.ifname, a.rig, a.product_code, a.no_complete_access))
