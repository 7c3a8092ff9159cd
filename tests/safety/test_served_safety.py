"""Safety through the runtime server as its own process, driven over its socket:
fault injection by IPC, malformed lines refused while the runtime lives on, the
runtime heartbeat in the status reply, the E-stop as a signal, and no network port."""

from __future__ import annotations

import os
import signal
import socket
import time
from pathlib import Path

import pytest

from runtime.errors import CommandRefused
from runtime.ipc.client import RuntimeClient

pytestmark = [pytest.mark.slow, pytest.mark.rt]



def wait_for(client: RuntimeClient, predicate, timeout_s: float = 10.0) -> dict:  # noqa: ANN001
    deadline = time.monotonic() + timeout_s
    while not predicate(status := client.call("status")):
        assert time.monotonic() < deadline, status
        time.sleep(0.05)
    return status


def start(client: RuntimeClient) -> None:
    client.call("start", preset="velocity-pi", rig=None, set={"duration_s": 30.0}, save=None)
    wait_for(client, lambda s: s["state"] == "running")


def test_inject_over_ipc_trips_and_clear_faults_lets_reset(served) -> None:  # noqa: ANN001
    client, _, _ = served
    start(client)
    result = client.call("inject", kind="drive_fault", axis="load", value=0x2310)
    assert "drive_fault" in result["injected"]
    status = wait_for(client, lambda s: s.get("run", {}).get("ended"))
    assert status["run"]["trips"][0]["interlock"] == "drive_fault_load"
    with pytest.raises(CommandRefused, match="still reports 0x2310"):
        client.call("reset")
    client.call("clear_faults")
    time.sleep(0.05)
    client.call("reset")
    wait_for(client, lambda s: s["state"] == "idle", 2.0)  # the live snapshot follows within 20 cycles


@pytest.mark.parametrize("args, words", [
    ({"kind": "melt"}, "unknown fault"),
    ({"kind": "encoder_jump", "value": 1e9}, "outside"),
    ({"kind": "encoder_jump", "axis": "middle", "value": 0.1}, "axis must be one of"),
])
def test_bad_injections_refused_and_nothing_changes(served, args: dict, words: str) -> None:  # noqa: ANN001
    client, _, _ = served
    start(client)
    with pytest.raises(CommandRefused, match=words):
        client.call("inject", **args)
    time.sleep(0.2)
    assert client.call("status")["state"] == "running"
    client.call("abort")


def test_injected_heartbeat_loss_trips_the_bench(served) -> None:  # noqa: ANN001
    client, _, _ = served
    client.call("heartbeat", client="test")
    start(client)
    client.call("inject", kind="heartbeat_loss")
    for _ in range(20):  # the console keeps beating, but nothing is relayed any more
        client.call("heartbeat", client="test")
        time.sleep(0.05)
    status = wait_for(client, lambda s: s.get("run", {}).get("ended"))
    assert status["run"]["trips"][0]["interlock"] == "console_heartbeat"


def test_status_carries_a_runtime_heartbeat_that_advances(served) -> None:  # noqa: ANN001
    client, _, _ = served
    first = client.call("status")["runtime_heartbeat"]
    time.sleep(0.2)
    second = client.call("status")["runtime_heartbeat"]
    assert second["loop_cycle"] > first["loop_cycle"]  # the loop cycles while idle too
    assert second["loop_alive"] and 0.0 <= second["age_s"] < 0.5


def test_malformed_lines_refused_and_the_runtime_lives_on(served) -> None:  # noqa: ANN001
    client, _, sock = served
    start(client)
    raw = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    raw.connect(str(sock))
    raw.settimeout(5.0)
    bad_lines = [b"not json\n", b'{"id": 1}\n', b'{"id": 2, "cmd": "set", "args": {"path": "x", "value": NaN}}\n',
                 b'{"id": 3, "cmd": "set", "args": {"path": "controller.velocity.kp", "value": 1e400}}\n',
                 b'{"id": 4, "cmd": "explode", "args": {}}\n', b"\xff\xfe\n", b"[" * 5000 + b"\n"]
    replies = b""
    for line in bad_lines:
        raw.sendall(line)
    while replies.count(b"\n") < len(bad_lines):
        replies += raw.recv(65536)
    raw.close()
    assert replies.count(b'"ok":false') == len(bad_lines), replies
    status = client.call("status")
    assert status["state"] == "running" and status["loop_alive"]
    client.call("abort")


def test_sigusr1_is_an_estop(served) -> None:  # noqa: ANN001
    client, proc, _ = served
    start(client)
    os.kill(proc.pid, signal.SIGUSR1)
    status = wait_for(client, lambda s: s.get("run", {}).get("ended"))
    assert status["run"]["trips"][0]["interlock"] == "estop"


def _listening_inodes() -> set[str]:
    inodes = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6", "/proc/net/udp", "/proc/net/udp6"):
        try:
            rows = Path(table).read_text().splitlines()[1:]
        except FileNotFoundError:
            continue
        for row in rows:
            fields = row.split()
            if table.endswith(("tcp", "tcp6")) and fields[3] != "0A":  # 0A: LISTEN
                continue
            inodes.add(fields[9])
    return inodes


def _socket_inodes(pid: int) -> set[str]:
    found = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            found.add(target[8:-1])
    return found


def test_nothing_listens_on_a_network_port(served) -> None:  # noqa: ANN001
    client, proc, _ = served
    start(client)
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
    pids = [proc.pid, *map(int, children)]
    assert len(pids) >= 2  # the server and its loop process
    listening = _listening_inodes()
    for pid in pids:
        assert not (_socket_inodes(pid) & listening), f"process {pid} listens on a network port"
    client.call("abort")
