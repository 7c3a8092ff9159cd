"""`motionbench status/stop/estop/reset` from a second session, against a served runtime."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from runtime.cli import main
from tests.console.conftest import RuntimeProcess

pytestmark = [pytest.mark.slow, pytest.mark.rt]


@pytest.fixture
def served(tmp_path: Path):
    proc = RuntimeProcess(tmp_path)
    try:
        yield proc
    finally:
        proc.close()


def test_no_runtime_exits_1(tmp_path: Path, capsys) -> None:
    assert main(["status", "--socket", str(tmp_path / "none.sock")]) == 1
    assert "no runtime at" in capsys.readouterr().err


def test_status_stop_estop_reset_end_to_end(served: RuntimeProcess, capsys) -> None:
    sock = str(served.socket)
    assert main(["status", "--socket", sock]) == 0
    assert "state idle on rig sim-console-test" in capsys.readouterr().out
    assert main(["reset", "--socket", sock]) == 2  # nothing to reset: the runtime's refusal, exit 2
    assert "refused" in capsys.readouterr().err
    served.client.call("start", preset="velocity-pi", set={"duration_s": 10.0})
    served.wait_status(lambda s: s["state"] == "running")
    assert main(["status", "--json", "--socket", sock]) == 0
    assert json.loads(capsys.readouterr().out)["run"]["preset"] == "velocity-pi"
    assert main(["estop", "--socket", sock]) == 0
    status = served.wait_status(lambda s: s["state"] == "tripped" and not s["live"]["torque_on"])
    assert status["run"]["trips"][0]["interlock"] == "estop"
    served.wait_status(lambda s: abs(s["live"]["motor_velocity_rad_s"]) < 0.5 and abs(s["live"]["load_velocity_rad_s"]) < 0.5)
    deadline = time.monotonic() + 30
    while main(["reset", "--socket", sock]) != 0:
        assert time.monotonic() < deadline, capsys.readouterr().err
        time.sleep(0.2)
    served.wait_status(lambda s: s["state"] == "idle")
    served.client.call("start", preset="velocity-pi", set={"duration_s": 10.0})
    served.wait_status(lambda s: s["state"] == "running")
    assert main(["stop", "--socket", sock]) == 0
    served.wait_status(lambda s: s["state"] == "idle")
