"""Drive a Runtime through a demo's playlist, one run after another.

The runner only starts runs and waits; every interlock stays in the loop process. A trip
(an E-stop from any session included) ends the playlist with the trip latched: the runner
never resets, and a start refused because the bench is tripped ends it too.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from runtime.demo.plan import DutyWindow, PlannedRun, gap_after, playlist
from runtime.demo.schema import LoadedDemo
from runtime.errors import MotionbenchError
from runtime.safety.supervisor import Trip

# how often a wait looks at the run and at the operator's keys (pause, skip, stop)
POLL_S = 0.05


class DemoClock(Protocol):
    """The time a demo is planned in: the wall clock, or a run's simulated time."""

    def now_s(self) -> float: ...

    def wait(self, seconds: float, wake: threading.Event) -> None:
        """Let `seconds` pass, or less when `wake` is set."""


class WallClock:
    def now_s(self) -> float:
        return time.monotonic()

    def wait(self, seconds: float, wake: threading.Event) -> None:
        wake.wait(max(0.0, seconds))


class SimulatedClock:
    """As fast as possible: rests and pauses pass at once, but are accounted, so the duty
    limit sees the same hour a wall-clock demo would."""

    def __init__(self) -> None:
        self._t = 0.0

    def now_s(self) -> float:
        return self._t

    def wait(self, seconds: float, wake: threading.Event) -> None:
        self._t += max(0.0, seconds)

    def advance(self, seconds: float) -> None:
        self._t += max(0.0, seconds)


@dataclass
class DemoState:
    """What a console shows of a demo (and `motionbench status` prints)."""

    state: str = "waiting"  # waiting, running, resting, paused, finished, stopped, tripped, refused
    planned: PlannedRun | None = None
    next_planned: PlannedRun | None = None
    rest_left_s: float = 0.0
    reason: str | None = None
    runs_done: int = 0
    rests_inserted_s: float = 0.0  # rest added by the duty limit, in all
    recordings: list[str] = field(default_factory=list)


class DemoRunner:
    """Runs one demo on a started Runtime.

    Args:
        runtime: a started runtime.Runtime (its rig is the demo's).
        loaded: the demo with every step's experiment checked (runtime.demo.schema.load_demo).
        save_dir: where each run's recording goes (`<demo>-r001-s02-<preset>.rrd`); None: none.
        clock: WallClock, or SimulatedClock for an as-fast-as-possible runtime.
    """

    def __init__(self, runtime: Any, loaded: LoadedDemo, save_dir: Path | None, clock: DemoClock) -> None:
        self.runtime = runtime
        self.loaded = loaded
        self.save_dir = save_dir
        self.clock = clock
        self.duty = DutyWindow(loaded.demo.duty.moving_s_per_hour if loaded.demo.duty else None)
        self.state = DemoState()
        self._lock = threading.Lock()
        self._wake = threading.Event()  # set by pause, skip and stop, to end a wait early
        self._paused = self._skip = self._stop = False
        self.on_progress: Any = None  # called with a line of text at each step (headless output)

    # -- the operator's keys (any thread) ----------------------------------------------

    def pause(self) -> None:
        """Hold the playlist after the current run (which goes on to its end)."""
        with self._lock:
            self._paused = True
        self._wake.set()

    def resume(self) -> None:
        with self._lock:
            self._paused = False
        self._wake.set()

    def skip(self) -> None:
        """End the current run (safe stop) or rest, and go on with the next step."""
        with self._lock:
            self._skip = True
        self._wake.set()
        if self.state.state == "running":
            self._call_quietly("stop")

    def stop(self, reason: str = "stopped by the operator") -> None:
        """End the playlist: the current run is safe-stopped, nothing more starts."""
        with self._lock:
            self._stop = True
            self.state.reason = self.state.reason or reason
        self._wake.set()
        if self.state.state == "running":
            self._call_quietly("stop")

    # -- the playlist ------------------------------------------------------------------

    def run(self) -> DemoState:
        """Play the demo to its end, its stop, or a trip; returns the final state."""
        runs = playlist(self.loaded.demo)
        planned = next(runs, None)
        while planned is not None and not self._stopped():
            following = next(runs, None)
            self.state.planned, self.state.next_planned = planned, following
            if not self._rest_before(planned) or not self._play(planned):
                break
            planned = following
            if planned is not None and not self._rest(gap_after(self.loaded.demo, self.state.planned.step)):
                break
        if self.state.state not in ("tripped", "refused"):
            self.state.state = "stopped" if self._stop else "finished"
        self.state.next_planned = None
        self._say(f"demo {self.loaded.demo.name}: {self.state.state}"
                  + (f" ({self.state.reason})" if self.state.reason else ""))
        return self.state

    def _rest_before(self, planned: PlannedRun) -> bool:
        """The duty limit's rest, if the next run would overrun the hour."""
        duration = self.loaded.experiments[planned.step].preset.duration_s
        rest = self.duty.rest_before(self.clock.now_s(), duration)
        if rest > 0:
            self.state.rests_inserted_s += rest
            self._say(f"  duty limit: resting {rest:.0f} s so the motors stay cool")
        return self._rest(rest)

    def _rest(self, seconds: float) -> bool:
        """Rest (and hold while paused); False when the demo was stopped or tripped meanwhile."""
        end = self.clock.now_s() + seconds
        while not self._stopped():
            with self._lock:
                if self._skip:
                    self._skip = False
                    return True
                paused = self._paused
            left = end - self.clock.now_s()
            self.state.state, self.state.rest_left_s = ("paused" if paused else "resting"), max(0.0, left)
            if left <= 0 and not paused:
                return not self._tripped_at_rest()
            self._wake.clear()
            self.clock.wait(POLL_S if paused else min(left, POLL_S) if isinstance(self.clock, WallClock) else left,
                            self._wake)
        return False

    def _tripped_at_rest(self) -> bool:
        """An E-stop between runs latches the bench: the playlist ends there."""
        state = self.runtime.status().get("state")
        if state in ("tripped", "braking"):
            self.state.state, self.state.reason = "tripped", self.state.reason or "tripped between runs (latched)"
            return True
        return False

    def _play(self, planned: PlannedRun) -> bool:
        """One run to its end; False when the playlist must end (trip, refusal, stop)."""
        experiment = self.loaded.experiments[planned.step]
        step = self.loaded.demo.steps[planned.step]
        save = self._save_path(planned, experiment.preset.name)
        self._say(f"  {planned.label()} {experiment.preset.name}" + (f": {step.caption}" if step.caption else ""))
        start = self.clock.now_s()
        try:
            run = self.runtime.start_run(experiment, save)
        except MotionbenchError as exc:
            self.state.state, self.state.reason = "refused", f"{experiment.preset.name} did not start: {exc}"
            return False
        self.state.state = "running"
        if save is not None:
            self.state.recordings.append(str(save))
        self._wait_run(run)
        moved_s = self._account(run, start)
        self.duty.record(self.clock.now_s() - moved_s, self.clock.now_s())
        self.state.runs_done += 1
        return self._judge(run, experiment.preset.name)

    def _wait_run(self, run: Any) -> None:
        while not run.ended.wait(POLL_S):
            if not self.runtime.process.is_alive():
                self.runtime.wait_run(timeout_s=10.0)

    def _account(self, run: Any, start_s: float) -> float:
        """The run's moving time on the demo's clock (simulated: its recorded duration)."""
        if isinstance(self.clock, SimulatedClock):
            moved = float(run.info.get("duration_s", run.experiment.preset.duration_s))
            self.clock.advance(moved)
            return moved
        return self.clock.now_s() - start_s

    def _judge(self, run: Any, name: str) -> bool:
        info = run.info
        if info.get("tripped") or info.get("fault"):
            trips = info.get("trips") or []
            what = _describe(trips[0]) if trips else info.get("fault") or "a trip"
            self.state.state = "tripped"
            self.state.reason = f"{name}: {what} (latched; reset by hand once the cause is gone)"
            self._say(f"    TRIPPED: {self.state.reason}")
            return False
        with self._lock:
            self._skip = False  # a skip during the run ended it; the next step starts after its rest
        self._say(f"    ok{': ' + str(run.save_path) if run.save_path else ''}")
        return True

    # -- helpers -----------------------------------------------------------------------

    def _stopped(self) -> bool:
        with self._lock:
            return self._stop

    def _save_path(self, planned: PlannedRun, preset_name: str) -> Path | None:
        """`<demo>-r001-s02-<preset>.rrd` in save_dir; an existing file is never overwritten."""
        if self.save_dir is None:
            return None
        base = f"{self.loaded.demo.name}-{planned.label()}-{preset_name}"
        path, n = self.save_dir / f"{base}.rrd", 1
        while path.exists():
            n += 1
            path = self.save_dir / f"{base}-{n}.rrd"
        return path

    def _call_quietly(self, command: str) -> None:
        try:
            self.runtime.call(command)
        except MotionbenchError:  # e.g. the run had just ended: nothing to stop
            pass

    def _say(self, text: str) -> None:
        if self.on_progress is not None:
            self.on_progress(text)

    def status(self) -> dict[str, Any]:
        """The demo's part of a status reply (plain JSON)."""
        s, demo = self.state, self.loaded.demo

        def entry(p: PlannedRun | None) -> dict[str, Any] | None:
            if p is None:
                return None
            step = demo.steps[p.step]
            return {"step": p.step, "round": p.round, "repetition": p.repetition,
                    "preset": self.loaded.experiments[p.step].preset.name, "caption": step.caption,
                    "duration_s": self.loaded.experiments[p.step].preset.duration_s}

        return {"name": demo.name, "description": demo.description, "state": s.state,
                "current": entry(s.planned), "next": entry(s.next_planned), "rest_left_s": s.rest_left_s,
                "reason": s.reason, "runs_done": s.runs_done, "repeat": demo.repeat,
                "steps": [{"preset": e.preset.name, "caption": st.caption}
                          for e, st in zip(self.loaded.experiments, demo.steps)],
                "recordings": s.recordings[-5:]}


def _describe(trip: dict[str, Any]) -> str:
    """A trip of a run's account in words (runtime.safety.supervisor.Trip.describe)."""
    return Trip(**{name: trip[name] for name in ("interlock", "value", "threshold", "time_s", "cycle")}).describe()
