"""Each flow of the console with Pilot, against a real runtime on the simulator:
start a preset, tune within and out of bounds, E-stop and reset, an invalid preset,
attach to a run in progress."""

from __future__ import annotations

import shutil
import threading
from pathlib import Path

import pytest

from console.app import ConsoleApp
from runtime.config.load import presets_dir
from runtime.ipc.client import RuntimeClient
from runtime.telemetry.readback import read_recording
from tests.console.conftest import RuntimeProcess
from tests.console.pilot import connected, logged, start, until

pytestmark = [pytest.mark.slow, pytest.mark.rt]


def tunable(app: ConsoleApp, path: str) -> float | None:
    return next((t.value for t in app.view.tunables if t.path == path), None)


async def edit(pilot, row: int, text: str) -> None:
    """Tune tab, highlight a row, Enter, replace the value, Enter."""
    await pilot.press("3")
    await pilot.press("home", *["down"] * row, "enter")
    await pilot.press(*["backspace"] * 12, *text, "enter")


async def test_pick_a_preset_start_it_see_it_run_and_stop(make_app, runtime: RuntimeProcess) -> None:
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start(pilot, "velocity-pi")
        assert app.active_tab == "run"
        run_view = app.query_one("RunView")
        await until(pilot, lambda: len(run_view.history.of("motor.velocity_rad_s")) >= 5, what="plot samples")
        await until(pilot, lambda: abs(app.view.signals["motor.velocity_rad_s"] - 10.0) < 0.5, what="10 rad/s")
        assert 0.0 < app.view.progress < 1.0
        assert app.view.save is not None and app.view.save.endswith(".rrd")
        await pilot.press("x")
        await until(pilot, lambda: app.view.state == "idle", what="idle after stop")
        assert logged(app, "stop: braking")
    status = runtime.wait_status(lambda s: s["run"]["ended"])
    assert status["run"]["tripped"] is False


async def test_plot_sets_cycle_with_p(make_app, runtime: RuntimeProcess) -> None:
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start(pilot, "position-cascade")
        await pilot.press("2", "p")
        rows = list(app.query("PlotRow"))
        assert [r.channel for r in rows][:3] == ["reference.position_rad", "motor.position_rad", "load.position_rad"]
        await until(pilot, lambda: len(app.query_one("RunView").history.of("reference.position_rad")) > 3)


async def test_tune_within_bounds_is_applied_and_recorded(make_app, runtime: RuntimeProcess) -> None:
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start(pilot, "velocity-pi")
        await until(pilot, lambda: tunable(app, "controller.velocity.kp") == 0.04, what="tunables in the status")
        await edit(pilot, 0, "0.06")
        # applied once the runtime's model prediction for it is back (the Tune preview): seconds when loaded
        await until(pilot, lambda: logged(app, "controller.velocity.kp = 0.06 applied at cycle"), what="applied",
                    timeout_s=90.0)
        await until(pilot, lambda: tunable(app, "controller.velocity.kp") == 0.06, what="new value in the table")
        save = Path(app.view.save)
        await pilot.press("escape", "x")  # the input keeps the focus after Enter: Escape leaves it
        await until(pilot, lambda: app.view.state == "idle")
    runtime.wait_status(lambda s: s["run"]["ended"])
    texts = [text for _, _, text in read_recording(save).events]
    assert "parameter: controller.velocity.kp = 0.06" in texts


@pytest.mark.parametrize("typed, words", [
    ("0.5", "allowed [0, 0.2]"),
    ("-0.01", "allowed [0, 0.2]"),
    ("nan", "not a finite number"),
    ("fast", "is not a number"),
])
async def test_tune_out_of_bounds_is_refused_and_nothing_changes(make_app, runtime: RuntimeProcess,
                                                                  typed: str, words: str) -> None:
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start(pilot, "velocity-pi")
        await until(pilot, lambda: tunable(app, "controller.velocity.kp") == 0.04)
        await edit(pilot, 0, typed)
        message = str(app.query_one("#tune-message").render())
        assert "refused by the console" in message and words in message and "nothing changed" in message
        await pilot.pause(0.3)
        assert tunable(app, "controller.velocity.kp") == 0.04
        assert runtime.status()["tunable"]["controller.velocity.kp"]["value"] == 0.04


async def test_tune_beyond_what_the_loop_realises_is_refused_with_why(make_app, runtime: RuntimeProcess) -> None:
    # the position gain's limit 2 / period_s (runtime.config.sampling_rules), from the runtime's period
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start(pilot, "position-cascade")
        await until(pilot, lambda: tunable(app, "controller.position.kp") == 15.0, what="tunables in the status")
        assert app.view.tunables[0].path == "controller.position.kp" and app.view.period_s == 0.001
        await edit(pilot, 0, "2500")
        message = str(app.query_one("#tune-message").render())
        assert "refused by the console" in message and "2 / period_s = 2000 1/s" in message
        await pilot.pause(0.3)
        assert runtime.status()["tunable"]["controller.position.kp"]["value"] == 15.0


async def test_tune_refused_by_the_runtime_shows_its_reason(make_app, runtime: RuntimeProcess) -> None:
    app = make_app(start_overrides={"duration_s": 0.3})
    async with app.run_test(size=(80, 24)) as pilot:
        await start(pilot, "velocity-pi", running=False)
        await until(pilot, lambda: app.view.preset == "velocity-pi" and bool(app.view.tunables))
        await until(pilot, lambda: app.view.state == "idle" and app.view.run_ended, what="the short run to end")
        await edit(pilot, 1, "1.0")  # within bounds: the console sends it, the runtime refuses
        await until(pilot, lambda: logged(app, "set refused by the runtime: no experiment is running"), timeout_s=90.0)
        assert "no experiment is running" in str(app.query_one("#tune-message").render())


async def test_estop_during_a_run_trips_latches_and_reset_is_deliberate(make_app, runtime: RuntimeProcess) -> None:
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start(pilot, "velocity-pi")
        await until(pilot, lambda: app.view.signals.get("motor.velocity_rad_s", 0) > 5, what="moving")
        await pilot.press("R")  # nothing latched: the runtime refuses and says why
        await until(pilot, lambda: logged(app, "reset refused by the runtime: reset refused: nothing to reset"))
        assert app.view.state == "running"
        await pilot.press("3", "home", "enter")  # E-stop works with the tuning input focused too
        assert app.focused is app.query_one("#tune-input")
        await pilot.press("ctrl+e")
        await until(pilot, lambda: app.view.state == "tripped" and bool(app.view.first_fault), what="tripped")
        await pilot.press("escape")
        assert app.view.first_fault.startswith("estop")
        await until(pilot, lambda: not app.view.torque_on, what="torque off after the safe stop")
        await pilot.pause(0.3)
        assert app.view.state == "tripped"  # latched until the reset
        await pilot.press("2")
        assert "first fault: E-stop pressed" in str(app.query_one("#run-trip").render())
        banner = app.query_one("#banner")
        assert banner.display and "TRIPPED" in banner.text and "R resets once the bench stands still" in banner.text
        await pilot.press("R")
        await until(pilot, lambda: app.view.state == "idle", what="idle after the reset")
        assert logged(app, "reset: latch cleared")


async def test_estop_works_on_every_tab_even_at_rest(make_app, runtime: RuntimeProcess) -> None:
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await connected(pilot)
        for tab in ("1", "2", "3", "4"):
            await pilot.press(tab, "ctrl+e")
            await until(pilot, lambda: app.view.state == "tripped", what=f"tripped from tab {tab}")
            await pilot.press("R")
            await until(pilot, lambda: app.view.state == "idle", what="reset")


async def test_a_preset_with_errors_is_shown_in_place_and_cannot_start(make_app, runtime: RuntimeProcess,
                                                                       tmp_path: Path) -> None:
    folder = tmp_path / "presets"
    folder.mkdir()
    shutil.copy(presets_dir() / "velocity-pi.yaml", folder)
    bad = (presets_dir() / "velocity-pi.yaml").read_text().replace("name: velocity-pi", "name: broken-pi")
    bad = bad.replace("kp: 0.04 ", "kp: -0.04").replace("max: 0.2}", "max: 0.2, step: 1}")
    (folder / "broken-pi.yaml").write_text(bad)
    app = make_app(presets_folder=folder)
    async with app.run_test(size=(80, 24)) as pilot:
        await connected(pilot)
        browser = app.query_one("PresetsView")
        assert [e.name for e in browser.entries] == ["broken-pi", "velocity-pi"]
        await pilot.press("1", "home")
        detail = str(app.query_one("#preset-detail").render())
        assert "INVALID" in detail and "broken-pi.yaml" in detail and "Traceback" not in detail
        assert "controller.velocity.kp: Input should be greater than or equal to 0 (got -0.04)" in detail
        assert "tunable.controller.velocity.kp: Extra inputs are not permitted" in detail
        await pilot.press("s")
        await until(pilot, lambda: logged(app, "broken-pi has errors and cannot start"))
        assert runtime.status()["state"] == "idle"
        await pilot.press("down")
        assert "INVALID" not in str(app.query_one("#preset-detail").render())


async def test_a_course_check_error_is_shown_in_the_browser(make_app, tmp_path: Path) -> None:
    """An error only the course's checks find (runtime.presets, handed in as the CLI does)."""
    folder = tmp_path / "presets"
    folder.mkdir()
    text = (presets_dir() / "ilc-basis.yaml").read_text()
    (folder / "ilc-basis.yaml").write_text(text.replace("basis_count: 50,", "basis_count: 800,"))
    app = make_app(presets_folder=folder)
    async with app.run_test(size=(80, 24)) as pilot:
        await connected(pilot)
        await pilot.press("1", "home")
        detail = str(app.query_one("#preset-detail").render())
        assert "INVALID" in detail and "Traceback" not in detail
        assert "ilc.basis_count: 800 basis functions for a trial of 700 samples" in detail, detail


async def test_a_new_console_attaches_to_a_running_experiment(make_app, runtime: RuntimeProcess) -> None:
    beating = threading.Event()

    def heartbeat() -> None:  # another console's heartbeat until this one has attached
        with RuntimeClient(runtime.socket) as other:
            while not beating.wait(0.1):
                other.call("heartbeat", client="other-console")

    thread = threading.Thread(target=heartbeat, daemon=True)
    thread.start()
    try:
        runtime.client.call("start", preset="position-cascade", set={"duration_s": 30.0})
        app = make_app()
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.view.state == "running" and app.view.preset == "position-cascade")
            beating.set()
            await pilot.press("2")
            await until(pilot, lambda: len(app.query_one("RunView").history.of("motor.position_rad")) > 5)
            await pilot.pause(1.0)  # only this console's heartbeat now keeps the run alive
            assert app.view.state == "running"
            assert "RUNNING" in str(app.query_one("#run-state").render())
    finally:
        beating.set()
        thread.join(2)


async def test_abort_turns_the_torque_off_at_once(make_app, runtime: RuntimeProcess) -> None:
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start(pilot, "position-cascade")
        await pilot.press("a")
        await until(pilot, lambda: logged(app, "abort: torque off at once"))
        await until(pilot, lambda: app.view.state == "idle" and not app.view.torque_on, what="idle, torque off")
    status = runtime.wait_status(lambda s: s["run"]["ended"])
    assert status["run"]["tripped"] is False and "torque off at once" in status["log"]


async def test_quitting_during_a_run_asks_first_and_leaves_the_runtime(make_app, runtime: RuntimeProcess) -> None:
    app = make_app()
    async with app.run_test(size=(80, 24)) as pilot:
        await start(pilot, "velocity-pi")
        await pilot.press("q")
        assert app.is_running and logged(app, "press q again to quit")
        await pilot.press("q")
        await until(pilot, lambda: not app.is_running, what="the console to quit")
    status = runtime.wait_status(lambda s: s["state"] == "tripped", timeout_s=20)  # on_console_loss: safe_stop
    assert status["loop_alive"]
    runtime.wait_status(lambda s: s["run"]["ended"] and s["run"]["trips"][0]["interlock"] == "console_heartbeat")
