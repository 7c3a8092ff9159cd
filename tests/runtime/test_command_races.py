"""Commands from two clients, interleaved at random, cannot weaken safety (issue 10.3):
threads against one Runtime on sim-paper at wall-clock pace, as fast as they can send.
Whatever the interleaving, the limits in force are the last accepted experiment's own,
no experiment starts while tripped, and no accepted run loses its recording."""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Iterator
from dataclasses import asdict
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from runtime.config.load import Experiment, load_rig
from runtime.errors import CommandRefused
from runtime.presets import load_preset
from runtime.safety.supervisor import EffectiveLimits
from runtime.loop_host import Runtime
from runtime.run_record import RunRecord
from runtime.telemetry.readback import read_recording

pytestmark = [pytest.mark.slow, pytest.mark.rt]

# three experiments with limits of their own (velocity-pi's step comes at 0.1 s)
VARIANTS = {
    "tight": ("velocity-pi", ("safety.overspeed_rad_s=12", "duration_s=0.6")),
    "loose": ("velocity-pi", ("safety.overspeed_rad_s=300", "duration_s=0.4")),
    "cascade": ("position-cascade", ("duration_s=0.5",)),
}
OPERATIONS = st.sampled_from(["start:tight", "start:loose", "start:cascade", "stop", "set", "estop", "reset",
                              "abort"])


@pytest.fixture(scope="module")
def experiments() -> dict[str, Experiment]:
    return {key: load_preset(name, overrides=overrides) for key, (name, overrides) in VARIANTS.items()}


@pytest.fixture(scope="module")
def runtime() -> Iterator[Runtime]:
    rig, _, _ = load_rig("sim-paper")
    rt = Runtime(rig, realtime=False)
    rt.start()
    try:
        yield rt
    finally:
        rt.close()


class Clients:
    """What the two clients did: the runs that were accepted, in the order of acceptance."""

    def __init__(self, runtime: Runtime, experiments: dict[str, Experiment], folder: Path) -> None:
        self.runtime, self.experiments, self.folder = runtime, experiments, folder
        self.accepted: list[tuple[RunRecord, EffectiveLimits]] = []
        self.names = itertools.count()
        self.lock = threading.Lock()

    def do(self, operation: str) -> None:
        rt = self.runtime
        try:
            if operation.startswith("start:"):
                exp = self.experiments[operation.split(":")[1]]
                with self.lock:
                    save = self.folder / f"run-{next(self.names)}.rrd"
                run = rt.start_run(exp, save)
                with self.lock:
                    self.accepted.append((run, EffectiveLimits.of(exp.rig.limits, exp.preset.safety)))
            elif operation == "set":
                rt.call("set", "controller.velocity.kp", 0.05)
            elif operation == "estop":
                rt.call("estop", "race test")
            else:
                rt.call(operation)
        except CommandRefused:
            pass

    def play(self, operations: list[str]) -> None:
        for operation in operations:
            self.do(operation)


def settle(runtime: Runtime) -> None:
    """Back to idle between examples: the run ended, the latch cleared at standstill."""
    run = runtime.run
    if run is not None and not run.ended.is_set():
        runtime.call("abort")
        runtime.wait_run(timeout_s=60)
    deadline = time.monotonic() + 60
    while True:
        try:
            runtime.call("reset")
        except CommandRefused as exc:
            if "nothing to reset" in str(exc):
                break
            assert time.monotonic() < deadline, str(exc)
            time.sleep(0.05)
        else:
            break
    runtime.drain_events()


def started_while_tripped(history: list[tuple[str, str]]) -> list[str]:
    """Every "start" that came after a trip or an E-stop with no "reset" between them."""
    latched, bad = False, []
    for kind, text in history:
        if kind in ("trip", "estop"):
            latched = True
        elif kind == "reset":
            latched = False
        elif kind == "start" and latched:
            bad.append(text)
    return bad


@settings(max_examples=12, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(first=st.lists(OPERATIONS, min_size=1, max_size=8), second=st.lists(OPERATIONS, min_size=1, max_size=8))
@example(first=["start:tight", "estop", "start:cascade"], second=["start:loose", "set"])  # issue 10's case
@example(first=["start:cascade", "start:tight"], second=["start:loose", "start:tight"])
def test_interleaved_commands_never_weaken_safety(runtime: Runtime, experiments, tmp_path_factory,
                                                  first: list[str], second: list[str]) -> None:
    settle(runtime)
    runtime.history.clear()
    clients = Clients(runtime, experiments, tmp_path_factory.mktemp("race"))
    before = runtime.call("limits")["limits"]
    threads = [threading.Thread(target=clients.play, args=(ops,)) for ops in (first, second)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(120)
    # the limits in force are the last accepted experiment's own (or, none accepted, unchanged)
    in_force = runtime.call("limits")["limits"]
    assert in_force == (asdict(clients.accepted[-1][1]) if clients.accepted else before)
    settle(runtime)
    assert started_while_tripped(list(runtime.history)) == []
    for run, _ in clients.accepted:  # every accepted run kept its recording, start to end
        assert run.ended.wait(60), run.experiment.preset.name
        kinds = [e.kind for e in read_recording(run.save_path).event_records]
        assert kinds[:1] == ["start"] and "end" in kinds, (run.save_path, kinds)
        assert run.info.get("fault") is None, run.info
