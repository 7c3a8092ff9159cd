"""A course preset through the runtime server's socket, as the console starts it: it runs at
wall-clock pace on the simulator, tunes live, and a state-feedback preset refuses gains it has not."""

from __future__ import annotations

import time

import pytest

from runtime.errors import CommandRefused
from runtime.ipc.client import RuntimeClient

pytestmark = [pytest.mark.slow, pytest.mark.rt]



def _status_until(client: RuntimeClient, done, timeout_s: float = 15.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while True:
        client.call("heartbeat", client="test")
        status = client.call("status")
        if done(status):
            return status
        assert time.monotonic() < deadline, status
        time.sleep(0.05)


def test_notch_prefilter_runs_through_the_server_and_tunes_live(server: RuntimeClient) -> None:
    server.call("heartbeat", client="test")
    server.call("start", preset="notch-prefilter", rig=None, set={"duration_s": 1.0}, save=None)
    _status_until(server, lambda s: s["state"] == "running")
    assert server.call("set", path="controller.velocity.kp", value=0.02)["value"] == 0.02
    status = _status_until(server, lambda s: s.get("run", {}).get("ended"))
    assert status["run"]["tripped"] is False and status["fault"] is None


def test_state_feedback_preset_runs_and_refuses_pid_gains(server: RuntimeClient) -> None:
    server.call("heartbeat", client="test")
    server.call("start", preset="lqr-observer", rig=None, set={"duration_s": 1.0}, save=None)
    _status_until(server, lambda s: s["state"] == "running")
    with pytest.raises(CommandRefused, match="not tunable"):
        server.call("set", path="controller.velocity.kp", value=0.05)
    status = _status_until(server, lambda s: s.get("run", {}).get("ended"))
    assert status["run"]["tripped"] is False and status["fault"] is None
