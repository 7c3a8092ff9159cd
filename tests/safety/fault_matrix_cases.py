"""The fault matrix: every `--inject` kind on the two core presets and both simulated
rigs, as fast as possible and at wall-clock pace, each through the real runtime.

Shared by `test_fault_matrix.py` (which asserts the outcomes) and
`benchmarks/fault_matrix.py` (which prints the table pasted into docs/safety.md).

At wall-clock pace a case runs `Runtime` (a spawned loop process on the simulator, its
forwarder) the way `motionbench run --inject` does: the fault is scheduled before the
start at its run time `at_s`. `heartbeat_loss` is the server's: the case sends console
heartbeats every 50 ms until the run reaches `at_s`, then injects it (so the console
falls silent then). As fast as possible a case runs the same `Loop` (the loop process'
code: cycle, supervisor, fault injector, simulator) in this process, cycle after cycle
(`safety_bench.Bench`), so that forty cases cost seconds, not a process start each, on a
loaded machine; the server's heartbeat loss has nothing to do there (the check is off).

Standstill is judged on the simulator's own plant state (`info["end"]["plant"]`), not
on the measured speeds: a frozen encoder reads zero, a lost bus repeats its last frame.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from runtime.backends.faults import parse_fault
from runtime.presets import load_preset
from runtime.loop_host import Runtime
from safety_bench import Bench

PRESETS = ("velocity-pi", "position-cascade")
RIGS = ("sim-paper", "sim-paper-real")
RUN_S = 2.0  # each preset's duration_s, cut short: the fault and the stop are what matter
# when the fault begins: velocity-pi holds 10 rad/s from 0.1 s on; position-cascade is
# mid-move (30 rad/s) at 0.3 s
FAULT_AT_S = {"velocity-pi": 1.0, "position-cascade": 0.3}
# one fault of each kind, as for --inject (at_s is added per preset)
FAULTS = (
    "encoder_freeze:axis=motor",
    "encoder_jump:axis=motor,value=1.0",
    "encoder_sign_flip:axis=motor",
    "external_torque:axis=load,value=0.8,duration_s=0.5",  # a push beyond one drive's 0.5 N*m
    "added_delay:value=0.005",
    "loop_stall:value=1.5",
    "drive_fault:axis=motor,value=0x2310",
    "bus_loss",
    "unstable_gains:value=2.0",
    "heartbeat_loss",
)
HEARTBEAT_EVERY_S = 0.05


@dataclass(frozen=True)
class Case:
    preset: str
    rig: str
    fault: str
    as_fast_as_possible: bool

    @property
    def kind(self) -> str:
        return self.fault.partition(":")[0]

    @property
    def at_s(self) -> float:
        return FAULT_AT_S[self.preset]

    @property
    def inject(self) -> str:
        return f"{self.fault}{',' if ':' in self.fault else ':'}at_s={self.at_s:g}"

    @property
    def id(self) -> str:
        pace = "afap" if self.as_fast_as_possible else "wall"
        return f"{self.kind}-{self.preset}-{self.rig}-{pace}"


def cases(as_fast_as_possible: bool) -> list[Case]:
    return [Case(preset, rig, fault, as_fast_as_possible) for rig in RIGS for preset in PRESETS for fault in FAULTS]


@dataclass(frozen=True)
class Outcome:
    """What one case did: the first interlock, when, and how the recording ended."""

    case: Case
    info: dict[str, Any]
    interlock: str | None  # the first trip, None: the run ended without one
    detection_s: float | None  # first trip's run time minus the fault's start
    ended_by: str  # "at rest" or "coast timeout" (runtime/safety/coast.py)
    coast_s: float  # coasting after torque off before the end
    end_time_s: float  # run time of the recording's last row
    last_torque_nm: tuple[float, float]  # the last recorded commands, motor and load
    last_state: int  # safety.state of the last row
    measured_end_rad_s: float  # the larger |speed| of the two axes at the end, as measured
    true_end_rad_s: float  # the same from the simulator's plant state
    peak_after_fault_rad_s: float  # the largest measured |speed| from the fault on
    peak_before_trip_rad_s: float  # ... before the first trip (or the fault, if none tripped)
    peak_after_trip_rad_s: float  # ... from the first trip (or the fault) on
    standstill_rad_s: float
    timeout_s: float

    @property
    def torque_off(self) -> bool:
        return self.last_torque_nm == (0.0, 0.0) and not self.info["end"]["torque_on"]

    @property
    def at_rest(self) -> bool:
        return self.true_end_rad_s < self.standstill_rad_s


def run_case(case: Case) -> Outcome:
    """Run one case on a fresh bench (at rest at zero) and judge its end."""
    exp = load_preset(case.preset, case.rig, [f"duration_s={RUN_S:g}"])
    if case.as_fast_as_possible:
        info, signals = _run_on_bench(case, exp)
        return _judge(case, exp, info, signals, case.at_s)
    return _run_served(case, exp)


def _run_on_bench(case: Case, exp: Any) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    spec = parse_fault(case.inject)
    bench = Bench(exp, as_fast_as_possible=True)
    try:
        if spec.kind != "heartbeat_loss":  # the server's fault; its check is off as fast as possible
            bench.inject(spec.kind, spec.axis, spec.value, spec.at_s, spec.duration_s)
        bench.start()
        bench.run_until_ended(max_s=RUN_S + 10.0)
        assert not bench.loop.recording, f"{case.id}: the run did not end"
        info = next(m[1] for m in iter(bench.conn.recv, None) if m[0] == "ended")
        return info, bench.signals()
    finally:
        bench.close()


def _run_served(case: Case, exp: Any) -> Outcome:
    spec = parse_fault(case.inject)
    # the loop process stays up after the run: with exit_when_idle, `wait_run` may see it
    # gone before the pipe reader has taken its "ended" message, and finish the run with no trips
    runtime = Runtime(exp.rig, seed=exp.preset.seed)
    runtime.start()
    try:
        if spec.kind == "heartbeat_loss":
            run = runtime.start_run(exp)
            fault_at_s = _console_then_silence(runtime, run, spec.at_s)
        else:  # scheduled before the start, as --inject does
            runtime.inject(spec.kind, spec.axis, spec.value, spec.at_s, spec.duration_s)
            run = runtime.start_run(exp)
            fault_at_s = case.at_s
        runtime.wait_run(timeout_s=120)
    finally:
        runtime.close()
    return _judge(case, exp, run.info, run.signals(), fault_at_s)


def _console_then_silence(runtime: Runtime, run: Any, at_s: float) -> float:
    """Heartbeats as a console sends them until the run reaches `at_s`, then the injected
    loss; returns the run time at which the console fell silent."""
    deadline = time.monotonic() + 30.0
    while not run.ended.is_set() and time.monotonic() < deadline:
        runtime.heartbeat()
        run_time_s = runtime.control.snapshot()["run_time_s"]  # the loop writes it every 20 cycles
        if run_time_s >= at_s:
            runtime.inject("heartbeat_loss")
            return run_time_s
        threading.Event().wait(HEARTBEAT_EVERY_S)
    raise AssertionError(f"the run never reached t={at_s} s")


def _judge(case: Case, exp: Any, info: dict[str, Any], sig: dict[str, np.ndarray], fault_at_s: float) -> Outcome:
    trips = info.get("trips", [])
    end = info["end"]
    speed = np.maximum(np.abs(sig["motor.velocity_rad_s"]), np.abs(sig["load.velocity_rad_s"]))
    after = sig["time_s"] >= fault_at_s
    tripped = sig["cycle"] >= trips[0]["cycle"] if trips else after
    plant = end["plant"]
    return Outcome(
        case=case, info=info,
        interlock=trips[0]["interlock"] if trips else None,
        detection_s=trips[0]["time_s"] - fault_at_s if trips else None,
        ended_by=end["by"], coast_s=end["coast_s"], end_time_s=float(sig["time_s"][-1]),
        last_torque_nm=(float(sig["motor.torque_cmd_nm"][-1]), float(sig["load.torque_cmd_nm"][-1])),
        last_state=int(sig["safety.state"][-1]),
        measured_end_rad_s=max(abs(end["motor_velocity_rad_s"]), abs(end["load_velocity_rad_s"])),
        true_end_rad_s=max(abs(plant["motor_velocity_rad_s"]), abs(plant["load_velocity_rad_s"])),
        peak_after_fault_rad_s=float(speed[after].max()) if after.any() else 0.0,
        peak_before_trip_rad_s=float(speed[~tripped].max()) if (~tripped).any() else 0.0,
        peak_after_trip_rad_s=float(speed[tripped].max()) if tripped.any() else 0.0,
        standstill_rad_s=exp.rig.limits.standstill_rad_s, timeout_s=exp.rig.limits.safe_stop_timeout_s)


# -- the table of docs/safety.md --------------------------------------------------------------

HEADER = ("| fault | preset | rig | as fast as possible: first interlock, detection | end | "
          "wall clock: first interlock, detection | end |")


def _trip(o: Outcome | None) -> str:
    if o is None:
        return "not run"
    if o.interlock is None:
        return "none"
    return f"`{o.interlock}` {o.detection_s * 1000:.0f} ms"


def _end(o: Outcome | None) -> str:
    """At rest (coasted how long with torque off), or the coasting limit; the plant's
    larger speed at the end, and the measured one where the two differ."""
    if o is None:
        return ""
    plant = f"{o.true_end_rad_s:.2f}"
    if abs(o.measured_end_rad_s - o.true_end_rad_s) > 0.1:
        plant += f" (measured {o.measured_end_rad_s:.2f})"
    if o.ended_by == "at rest":
        how = f"at rest, coasted {o.coast_s:.2f} s" if o.coast_s > 0 else "at rest"
    else:
        how = f"coast limit {o.coast_s:.1f} s, " + ("at rest" if o.at_rest else "NOT at rest")
    return f"{how}; {plant} rad/s"


def table(outcomes: list[Outcome]) -> str:
    """One row per fault, preset and rig; the two paces side by side."""
    by_case = {o.case: o for o in outcomes}
    keys = sorted({(c.kind, c.preset, c.rig, c.fault) for c in by_case},
                  key=lambda k: (FAULTS.index(k[3]), PRESETS.index(k[1]), RIGS.index(k[2])))
    rows = [HEADER, "|" + "---|" * (HEADER.count(" | ") + 1)]
    for kind, preset, rig, fault in keys:
        afap = by_case.get(Case(preset, rig, fault, True))
        wall = by_case.get(Case(preset, rig, fault, False))
        rows.append(f"| `{kind}` | {preset} | {rig} | {_trip(afap)} | {_end(afap)} | {_trip(wall)} | {_end(wall)} |")
    return "\n".join(rows)
