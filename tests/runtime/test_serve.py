"""The runtime server as its own process at wall-clock pace, driven through its
socket: start, tune, refuse, E-stop, reset, heartbeat loss, stop."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from runtime.errors import CommandRefused
from runtime.ipc.client import RuntimeClient
from runtime.telemetry.readback import read_recording

pytestmark = [pytest.mark.slow, pytest.mark.rt]



def wait_state(client: RuntimeClient, state: str, timeout_s: float = 10.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while True:
        status = client.call("status")
        if status["state"] == state:
            return status
        assert time.monotonic() < deadline, f"state {status['state']}, wanted {state}: {status}"
        time.sleep(0.05)


def start(client: RuntimeClient, save: Path | None = None, duration_s: float = 30.0) -> None:
    client.call("start", preset="velocity-pi", rig=None, set={"duration_s": duration_s},
                save=str(save) if save else None)
    wait_state(client, "running")


def test_socket_is_owner_only(server: RuntimeClient, tmp_path: Path) -> None:
    assert (tmp_path / "rt.sock").stat().st_mode & 0o777 == 0o600


def test_tune_within_bounds_applied_and_recorded(server: RuntimeClient, tmp_path: Path) -> None:
    save = tmp_path / "tune.rrd"
    start(server, save)
    result = server.call("set", path="controller.velocity.kp", value=0.06)
    assert result["value"] == 0.06 and result["cycle"] > 0
    server.call("stop")
    wait_state(server, "idle")
    deadline = time.monotonic() + 10
    while not (status := server.call("status"))["run"]["ended"]:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    assert status["run"]["tripped"] is False
    texts = [text for _, _, text in read_recording(save).events]
    assert "parameter: controller.velocity.kp = 0.06" in texts


@pytest.mark.parametrize("path, value, words", [
    ("controller.velocity.kp", 0.5, "allowed [0.0, 0.2]"),
    ("controller.velocity.kp", -0.01, "allowed"),
    ("controller.velocity.kd", 0.001, "not tunable"),
    ("duration_s", 1.0, "not tunable"),
])
def test_tune_out_of_bounds_refused_and_nothing_changes(server: RuntimeClient, path: str, value: float,
                                                        words: str) -> None:
    start(server)
    with pytest.raises(CommandRefused, match=words.replace("[", r"\[").replace("]", r"\]")):
        server.call("set", path=path, value=value)
    assert server.call("status")["state"] == "running"
    server.call("abort")


def test_estop_trips_latches_and_reset_rules(server: RuntimeClient) -> None:
    start(server)
    time.sleep(0.3)  # moving at 10 rad/s
    server.call("estop", reason="test")
    status = wait_state(server, "tripped", 2.0)
    with pytest.raises(CommandRefused, match="reset refused"):
        server.call("reset")  # still braking or moving
    deadline = time.monotonic() + 10
    while server.call("status")["live"]["torque_on"]:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(0.2)
    with pytest.raises(CommandRefused, match="reset first"):
        server.call("start", preset="velocity-pi", rig=None, set={}, save=None)
    status = server.call("status")
    assert status["state"] == "tripped"
    assert status["run"]["trips"][0]["interlock"] == "estop"
    server.call("reset")
    wait_state(server, "idle")
    start(server)  # re-enable works after the reset
    server.call("abort")


def test_console_heartbeat_loss_trips(server: RuntimeClient) -> None:
    server.call("heartbeat", client="test")
    start(server)
    server.call("heartbeat", client="test")
    status = wait_state(server, "tripped", 3.0)  # no more heartbeats: 0.5 s timeout
    deadline = time.monotonic() + 10
    while not status.get("run", {}).get("ended"):
        assert time.monotonic() < deadline
        time.sleep(0.05)
        status = server.call("status")
    assert status["run"]["trips"][0]["interlock"] == "console_heartbeat"
    with pytest.raises(CommandRefused, match="heartbeat"):
        server.call("reset")  # the cause is still there
    server.call("heartbeat", client="test")
    server.call("reset")
    wait_state(server, "idle", 1.0)
