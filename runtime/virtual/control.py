"""The virtual drives' control socket: status queries and fault injection.

A Unix datagram socket per interface, JSON one request -> one reply. Commands:
`status`; `drop` {frames}; `zero_wkc` {frames}; `corrupt` {frames}; `delay` {us}; `fault` {drive, code};
`quick_stop` {drive, active} (the drive's quick-stop input); `power_cycle` {drive}; `quit`. Drives are numbered from 1 in bus order.
"""

from __future__ import annotations

import json
import os
import socket
import tempfile
from pathlib import Path
from typing import Any

from runtime.errors import BackendError


def socket_path(ifname: str) -> Path:
    """Where the virtual drives on `ifname` listen ($MOTIONBENCH_VIRTUAL_DIR or the temp folder)."""
    folder = Path(os.environ.get("MOTIONBENCH_VIRTUAL_DIR", tempfile.gettempdir()))
    return folder / f"motionbench-virtual-{ifname}.sock"


def request(ifname: str, command: str, timeout_s: float = 1.0, **args: Any) -> dict[str, Any]:
    """Send one command to the virtual drives on `ifname` and return their reply.

    Raises:
        BackendError: no virtual drives answer on that interface.
    """
    path = socket_path(ifname)
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
        sock.bind("")  # autobind: an abstract address the reply comes back to
        sock.settimeout(timeout_s)
        try:
            sock.sendto(json.dumps({"cmd": command, **args}).encode(), str(path))
            reply = json.loads(sock.recv(65536))
        except (OSError, TimeoutError) as exc:
            raise BackendError(f"no virtual drives answer on {ifname} ({path}): {exc}") from exc
    if "error" in reply:
        raise BackendError(f"virtual drives on {ifname}: {reply['error']}")
    return reply


def running(ifname: str) -> bool:
    try:
        request(ifname, "status", timeout_s=0.3)
    except BackendError:
        return False
    return True
