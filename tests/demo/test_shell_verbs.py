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


def test_shutdown_is_refused_during_a_run_and_ends_an_idle_runtime(served: RuntimeProcess, capsys) -> None:
    sock = str(served.socket)
    served.client.call("start", preset="velocity-pi", set={"duration_s": 10.0})
    served.wait_status(lambda s: s["state"] == "running")
    assert main(["shutdown", "--socket", sock]) == 2
    assert "a run is in progress" in capsys.readouterr().err
    assert served.proc.poll() is None  # the run goes on
    assert main(["stop", "--socket", sock]) == 0
    served.wait_status(lambda s: s["state"] == "idle")
    assert main(["shutdown", "--socket", sock]) == 0
    assert served.proc.wait(60) == 0  # a clean end: the socket removed
    assert not served.socket.exists()


def test_console_rig_is_not_silently_another_runtimes(served: RuntimeProcess, capsys) -> None:
    """`motionbench console --rig X` while a runtime on another rig answers: refused, naming
    both rigs and how to end that runtime, before any screen opens."""
    from console.cli import refuse_another_rig
    from console.link import ConsoleError

    with pytest.raises(ConsoleError, match="drives rig sim-console-test, not ethercat-virtual.*motionbench shutdown"):
        refuse_another_rig(served.socket, "ethercat-virtual")
    refuse_another_rig(served.socket, str(served.folder / "sim-console-test.yaml"))  # its own rig: attached
    with pytest.raises(ConsoleError, match="--rig: .*no such rig file"):
        refuse_another_rig(served.socket, "no-such-rig")
