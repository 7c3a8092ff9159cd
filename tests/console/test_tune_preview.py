"""The Tune preview (issue 14) with Pilot against a real runtime on the simulator: the
model's prediction for a typed value beside the current loop's, computed by the runtime
(`analyze`), and a value it predicts unstable applied only on a second Enter.

position-cascade's velocity kp: 0.05 is stable on the rig's model (Ms about 2.3), 0.2 is
not (runtime/design/preview.py on sim-paper; checked in test_the_runtime_predicts_...)."""

from __future__ import annotations

import pytest

from console.app import ConsoleApp
from runtime.ipc.client import RuntimeClient
from runtime.errors import CommandRefused
from tests.console.conftest import RuntimeProcess
from tests.console.pilot import logged, start, until

pytestmark = [pytest.mark.slow, pytest.mark.rt]

VELOCITY_KP = "controller.velocity.kp"
ROW = 1  # position-cascade: position kp, velocity kp, velocity ki
PREDICTION_S = 90.0  # two loop analyses in the runtime: about a second each, many on a loaded 2-core machine


def tunable(app: ConsoleApp, path: str) -> float | None:
    return next((t.value for t in app.view.tunables if t.path == path), None)


def shown(app: ConsoleApp, widget: str) -> str:
    return str(app.query_one(widget).render())


async def type_value(pilot, text: str) -> None:
    """Tune tab, the velocity kp row, Enter, replace the value (not yet Enter)."""
    await pilot.press("3")
    await pilot.press("home", *["down"] * ROW, "enter")
    await pilot.press(*["backspace"] * 12, *text)


async def test_typed_value_shows_the_prediction_beside_the_current_loop(make_app, runtime: RuntimeProcess) -> None:
    app = make_app()
    async with app.run_test(size=(100, 40)) as pilot:
        await start(pilot, "position-cascade")
        await until(pilot, lambda: tunable(app, VELOCITY_KP) == 0.04, what="tunables in the status")
        await type_value(pilot, "0.05")
        await until(pilot, lambda: "sensitivity peak Ms" in shown(app, "#tune-prediction"), what="the prediction",
                    timeout_s=PREDICTION_S)
        text = shown(app, "#tune-prediction")
        assert "kp = 0.05" in text and "gain margin" in text and "flexible mode" in text and "zeta" in text
        assert "UNSTABLE" not in text
        assert tunable(app, VELOCITY_KP) == 0.04  # typing applies nothing
        await pilot.press("enter")  # predicted stable: applied at once
        await until(pilot, lambda: logged(app, f"{VELOCITY_KP} = 0.05 applied at cycle"), what="applied", timeout_s=PREDICTION_S)
        await until(pilot, lambda: tunable(app, VELOCITY_KP) == 0.05, what="the new value in the status")
        await pilot.pause()
        assert not app.query_one("#tune-prediction").display  # its "now" (kp 0.04) is no longer now


async def test_a_value_predicted_unstable_needs_a_second_enter(make_app, runtime: RuntimeProcess) -> None:
    app = make_app()
    async with app.run_test(size=(100, 40)) as pilot:
        await start(pilot, "position-cascade")
        await until(pilot, lambda: tunable(app, VELOCITY_KP) == 0.04, what="tunables in the status")
        await type_value(pilot, "0.2")
        await pilot.press("enter")  # before or after the prediction arrives: it is waited for
        await until(pilot, lambda: "UNSTABLE" in shown(app, "#tune-message"), what="the unstable warning",
                    timeout_s=PREDICTION_S)
        assert "Enter again applies it anyway, Esc cancels" in shown(app, "#tune-message")
        assert "NO" in shown(app, "#tune-prediction")  # the proposed loop's 'stable' row
        await pilot.pause(0.5)
        assert tunable(app, VELOCITY_KP) == 0.04 and runtime.status()["tunable"][VELOCITY_KP]["value"] == 0.04
        await pilot.press("enter")  # the second confirmation
        await until(pilot, lambda: logged(app, f"{VELOCITY_KP} = 0.2 applied at cycle"), what="applied on confirming")
        await pilot.press("escape", "ctrl+e")  # the loop the model called unstable: stop it


def test_the_runtime_predicts_over_its_socket(runtime: RuntimeProcess) -> None:
    """`analyze` without a console: refused without a run, and names a non-tunable path."""
    client: RuntimeClient = runtime.client
    with pytest.raises(CommandRefused, match="no experiment is running"):
        client.call("analyze", path=VELOCITY_KP, value=0.05)
    client.call("heartbeat", client="test-analyze")
    client.call("start", preset="position-cascade", set={"duration_s": 30.0})
    runtime.wait_status(lambda s: s["state"] == "running")
    with pytest.raises(CommandRefused, match="not tunable in position-cascade"):
        client.call("analyze", path="controller.velocity.kd", value=0.0)
    client.call("heartbeat", client="test-analyze")  # no console beats here: the run ends soon after
    reply = client.call("analyze", path=VELOCITY_KP, value=0.2)
    assert reply["unstable"] is True and reply["current"]["stable"] is True
    assert reply["proposed"]["covered"] and reply["current"]["sensitivity_peak"] > 1.0
