"""A real loop on the real simulator, driven cycle by cycle from the test.

`Bench` builds what the loop process builds (a `FaultInjector` over a `SimBackend`,
the shared-memory rings, the control block, a pipe for commands) and runs
`Loop.cycle` itself with a synthetic wall clock, so that the loop-timing interlock
sees exactly the gaps a test chooses and nothing depends on this machine's speed.
"""

from __future__ import annotations

import copy
import multiprocessing as mp
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from runtime.backends.faults import FaultInjector
from runtime.backends.sim import SimBackend
from runtime.channels import CHANNELS
from runtime.config.load import Experiment, apply_assignment, presets_dir
from runtime.errors import CommandRefused
from runtime.loop.control import ControlBlock
from runtime.loop.cycle import Loop
from runtime.presets import load_preset
from runtime.safety.supervisor import TRIPPED
from runtime.telemetry.events import Event, EventRing
from runtime.telemetry.ring import SignalRing


def experiment(tmp_path: Path, preset: str, rig_changes: dict[str, Any] | None = None,
               sets: tuple[str, ...] = (), rig: str = "sim-paper") -> Experiment:
    """A shipped preset on a copy of a shipped rig with `rig_changes` (dotted paths) applied."""
    data = yaml.safe_load((presets_dir() / "rigs" / f"{rig}.yaml").read_text())
    data = copy.deepcopy(data)
    for path, value in (rig_changes or {}).items():
        apply_assignment(data, path, value)
    rig_path = tmp_path / f"{rig}-changed.yaml"
    rig_path.write_text(yaml.safe_dump(data))
    return load_preset(preset, rig_path, sets)


class Bench:
    """One loop, its simulator and its rings; `close()` frees the shared memory."""

    def __init__(self, exp: Experiment, as_fast_as_possible: bool = False) -> None:
        self.exp = exp
        self.backend = FaultInjector(SimBackend(exp.rig, seed=exp.preset.seed))
        self.ring = SignalRing.create(CHANNELS, 1 << 15)
        self.events_ring = EventRing.create(1024)
        self.control = ControlBlock.create()
        self.conn, child = mp.Pipe()
        self.loop = Loop(self.backend, exp.rig, self.ring, self.events_ring, self.control, child,
                         as_fast_as_possible=as_fast_as_possible, exit_when_idle=False)
        self.period_ns = round(exp.rig.period_s * 1e9)
        self.clock_ns = 10**12
        self.rows: list[np.ndarray] = []
        self.events: list[Event] = []
        self.backend.open()

    # -- commands --------------------------------------------------------------------------

    def command(self, kind: str, *args: Any) -> Any:
        """Send a command to the loop between two cycles; CommandRefused if it refused."""
        self.loop.handle((kind, *args))
        while True:
            message = self.conn.recv()
            if message[0] == "reply":
                break
        _, _, ok, result = message
        if not ok:
            raise CommandRefused(result)
        return result

    def start(self) -> None:
        self.command("start", self.exp)

    def inject(self, kind: str, axis: str = "motor", value: float | None = None,
               at_s: float | None = None, duration_s: float | None = None) -> None:
        self.command("inject", kind, axis, value, at_s, duration_s)

    # -- cycles --------------------------------------------------------------------------------

    def step(self, cycles: int = 1, gap_s: float | None = None) -> None:
        """Run cycles, each `gap_s` (default: one period) of wall clock after the previous."""
        gap_ns = self.period_ns if gap_s is None else round(gap_s * 1e9)
        for _ in range(cycles):
            self.clock_ns += gap_ns
            self.loop.cycle(self.clock_ns, 0.0)
        self.drain()

    def run_until_ended(self, max_s: float) -> None:
        """Cycle until the run ended (idle, or tripped with torque off) or `max_s` passed."""
        for _ in range(round(max_s / self.exp.rig.period_s / 100)):
            if not self.loop.recording:
                break
            self.step(100)
        self.step(5)  # a few cycles more: nothing may move or be written after the end

    def drain(self) -> None:
        rows = self.ring.read_available()
        if len(rows):
            self.rows.append(rows)
        self.events += self.events_ring.read_available()

    # -- what happened ---------------------------------------------------------------------------

    def signals(self) -> dict[str, np.ndarray]:
        rows = np.concatenate(self.rows) if self.rows else np.zeros((0, len(CHANNELS)))
        return {name: rows[:, i] for i, name in enumerate(CHANNELS)}

    @property
    def supervisor(self):  # noqa: ANN201 - the loop's Supervisor
        return self.loop.supervisor

    def tripped(self) -> bool:
        return self.supervisor.state == TRIPPED

    def trip_events(self) -> list[Event]:
        return [e for e in self.events if e.kind == "trip"]

    def close(self) -> None:
        self.backend.close()
        self.ring.close()
        self.ring.unlink()
        self.events_ring.close()
        self.events_ring.unlink()
        self.control.close()
        self.conn.close()
