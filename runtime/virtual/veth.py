"""Create and remove the veth pair the master and the virtual drives talk over.

`ip link add MASTER type veth peer name DRIVES`: the master (pysoem) opens MASTER, the
virtual drives answer on DRIVES. Needs root (CAP_NET_ADMIN); `unavailable_reason`
says why not, for tests to skip with.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from runtime.errors import BackendError


def exists(ifname: str) -> bool:
    return Path("/sys/class/net", ifname).exists()


def unavailable_reason() -> str | None:
    """Why a veth pair cannot be made here, or None when it can."""
    if shutil.which("ip") is None:
        return "the `ip` command (iproute2) is not installed"
    if os.geteuid() != 0:
        return "creating a veth pair needs root (CAP_NET_ADMIN); run the tests as root, as CI does"
    return None


def _ip(*args: str) -> None:
    result = subprocess.run(["ip", *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise BackendError(f"`ip {' '.join(args)}` failed: {result.stderr.strip() or result.returncode}")


def create(master_ifname: str, drives_ifname: str) -> bool:
    """Create the pair and bring both ends up; False if it already existed."""
    if exists(master_ifname) and exists(drives_ifname):
        return False
    reason = unavailable_reason()
    if reason:
        raise BackendError(f"cannot create veth pair {master_ifname}/{drives_ifname}: {reason}")
    _ip("link", "add", master_ifname, "type", "veth", "peer", "name", drives_ifname)
    for name in (master_ifname, drives_ifname):
        _ip("link", "set", name, "up")
    return True


def remove(master_ifname: str) -> None:
    """Remove the pair (deleting one end deletes both); nothing if it is gone."""
    if exists(master_ifname):
        _ip("link", "del", master_ifname)
