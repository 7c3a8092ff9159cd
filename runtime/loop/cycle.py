"""The cycle: read -> chain -> safety supervisor -> write -> publish, at absolute deadlines.

This module runs inside the loop process. It never imports textual or rerun, never
blocks on IPC (the command pipe is polled, replies are a few bytes) or disk, and
allocates nothing per cycle beyond CPython's float boxes. Its `run` is the loop's
error boundary: any exception becomes a latched fault with torque off.
"""

from __future__ import annotations

import time
import traceback
from dataclasses import asdict
from multiprocessing.connection import Connection
from typing import Any

from runtime import channels as ch
from runtime.backends.base import PlantBackend, Sensors
from runtime.backends.faults import FaultInjector, FaultSpec
from runtime.config.load import Experiment
from runtime.config.sampling_rules import tuning_problem
from runtime.config.schema import Rig
from runtime.errors import CommandRefused
from runtime.experiment import ExperimentChain, build_chain
from runtime.loop.control import ControlBlock
from runtime.loop.realtime import now_ns, sleep_until
from runtime.loop.safety_commands import SafetyCommands
from runtime.safety.coast import Coast
from runtime.safety.supervisor import IDLE, RUNNING, TRIPPED, EffectiveLimits, Supervisor
from runtime.telemetry.events import Event, EventRing
from runtime.telemetry.ring import SignalRing

SNAPSHOT_EVERY = 20  # cycles between live snapshots in the control block




class Loop(SafetyCommands):
    """Owns the backend and the supervisor; runs experiments one after another."""

    def __init__(self, backend: PlantBackend, rig: Rig, ring: SignalRing, events: EventRing,
                 control: ControlBlock, conn: Connection, as_fast_as_possible: bool,
                 exit_when_idle: bool) -> None:
        self.backend, self.rig, self.ring, self.events = backend, rig, ring, events
        self.control, self.conn = control, conn
        self.afap, self.exit_when_idle = as_fast_as_possible, exit_when_idle
        self.period_s = rig.period_s
        self.period_ns = round(rig.period_s * 1e9)
        self.sensors = Sensors()
        # the cycle's row, written through a memoryview: a store costs two thirds of an array's
        self.row = memoryview(ring.new_row())
        self.supervisor = Supervisor(EffectiveLimits.of(rig.limits), rig.period_s)
        # after torque off the run goes on until the bench is at rest (runtime/safety/coast.py)
        self.coast = Coast(rig.limits.standstill_rad_s, rig.period_s, rig.limits.safe_stop_timeout_s)
        self.chain: ExperimentChain | None = None
        self.run_cycle = 0  # cycles since the current run started
        self.loop_cycle = 0
        self.overruns = 0
        self.quit = False
        self.enabled = False
        self.recording = False
        self.heartbeat_timeout_s = rig.limits.heartbeat_timeout_s
        self.run_info: dict[str, Any] = {}
        self.previous_wake_ns: int | None = None  # for the loop-timing interlock (wall clock only)
        self.injector = backend if isinstance(backend, FaultInjector) else None
        self.loop_faults: list[FaultSpec] = []  # unstable gains and heartbeat losses waiting for their at_s
        self.heartbeat_lost_since: float | None = None  # monotonic time an injected heartbeat loss began
        self.faults_pending = False  # something to tick at the top of the cycle
        self.orphaned = False  # the server's end of the pipe is gone: safe stop, then exit
        self.commands_handled = 0  # numbers the replies (handle)

    # -- commands -------------------------------------------------------------------

    def handle(self, message: tuple) -> None:
        """Apply one command between two cycles and send its reply, numbered: the n-th
        command's reply carries n, so the server can tell a late reply from the one it waits for."""
        kind, *args = message
        self.commands_handled += 1
        try:
            result = getattr(self, f"_cmd_{kind}")(*args)
            self.conn.send(("reply", self.commands_handled, True, result))
        except CommandRefused as exc:
            self.conn.send(("reply", self.commands_handled, False, str(exc)))

    def _cmd_start(self, experiment: Experiment, chain: ExperimentChain | None = None) -> dict[str, Any]:
        """Start `experiment` with its chain as the server built it (`build_chain`), or
        built here when none is given; either way before anything moves."""
        self.previous_wake_ns = None  # receiving or building a chain takes its time: not a stall
        # a refusal changes nothing: checked before a chain is built or a limit replaced, and
        # the supervisor takes the new limits only together with its acceptance (arm_with)
        refusal = self.supervisor.start_refusal()
        if refusal:
            raise CommandRefused(refusal)
        if self.recording:  # a run that ended its braking but still coasts to rest
            raise CommandRefused("the previous run is still recording while the bench coasts to rest; "
                                 "start again when it has ended")
        if chain is None:
            chain = build_chain(experiment)
        self.backend.read(self.sensors)
        limits = EffectiveLimits.of(experiment.rig.limits, experiment.preset.safety)
        refusal = self.supervisor.arm_with(limits, self.sensors.motor_position_rad, self.sensors.load_position_rad)
        if refusal:
            raise CommandRefused(refusal)
        excitation = experiment.preset.excitation
        self.supervisor.restart(self.sensors, judge_following=excitation is None or excitation.loop == "closed",
                                judge_oscillation=excitation is None)
        chain.start(self.sensors)
        self.chain, self.run_cycle, self.overruns, self.recording = chain, 0, 0, True
        self.coast.begin(already_at_rest=False)
        self.heartbeat_timeout_s = self.supervisor.limits.heartbeat_timeout_s
        self.run_info = {"preset": experiment.preset.name, "started_cycle": self.loop_cycle}
        self._event("start", f"{experiment.preset.name} on {experiment.rig.name}",
                    {"preset": experiment.preset.name, "rig": experiment.rig.name})
        return {"started": experiment.preset.name}

    def _cmd_stop(self) -> dict[str, Any]:
        if self.supervisor.state != RUNNING:
            raise CommandRefused("no experiment is running")
        self._stop("stop requested")
        return {}

    def _cmd_abort(self) -> dict[str, Any]:
        """Torque off at once (STO-like), the run ends without braking."""
        if self.supervisor.state == IDLE and not self.recording:
            raise CommandRefused("nothing to abort")
        self._event("abort", "torque off at once", {})
        self.supervisor.abort()
        return {}

    def _cmd_estop(self, reason: str) -> dict[str, Any]:
        trip = self.supervisor.trip("estop", 1.0, 0.0, self.run_time(), self.run_cycle)
        self._event("estop", reason or "operator", asdict(trip))
        # when it latched, in the clock the server shares (CLOCK_MONOTONIC): the server
        # reports it against the time it received the request
        return {"latched_s": time.monotonic(), "loop_cycle": self.loop_cycle}

    def _cmd_reset(self) -> dict[str, Any]:
        s = self.sensors
        reset_faults = getattr(self.backend, "reset_faults", None)  # EtherCAT: bit 7 edge, on request only
        if reset_faults is not None and (s.drive_fault_code or s.load_drive_fault_code):
            reset_faults()
        causes = self._causes_present()
        refusal = self.supervisor.reset_refusal(s.motor_velocity_rad_s, s.load_velocity_rad_s,
                                                s.motor_position_rad - s.load_position_rad, causes)
        if refusal:
            raise CommandRefused(f"reset refused: {refusal}")
        self.supervisor.reset()
        self._event("reset", "latch cleared", {})
        return {}

    def _cmd_set(self, path: str, value: float) -> dict[str, Any]:
        if self.chain is None or self.supervisor.state != RUNNING:
            raise CommandRefused("no experiment is running")
        if isinstance(value, bool) or not isinstance(path, str):
            raise CommandRefused(f"set {path!r}: value must be a finite number, got {value!r}")
        bounds = self.chain.preset.tunable.get(path)
        if bounds is None:
            raise CommandRefused(f"{path} is not tunable in {self.chain.preset.name}")
        # before the bounds, so that the refusal says why (the load-time rule keeps the bounds inside)
        unrealisable = tuning_problem(path, value, self.period_s) if isinstance(value, (int, float)) else None
        if unrealisable:
            raise CommandRefused(unrealisable)
        if not (isinstance(value, (int, float)) and bounds.min <= value <= bounds.max):
            raise CommandRefused(f"{path}={value!r} refused: allowed [{bounds.min}, {bounds.max}]")
        self.chain.set_param(path, float(value))
        self._event("parameter", f"{path} = {value:g}", {"path": path, "value": float(value)})
        return {"path": path, "value": float(value), "cycle": self.run_cycle}

    def _cmd_limits(self) -> dict[str, Any]:
        """The limits in force and whose they are: the running experiment's own, or the
        last accepted one's (a refused start never replaces them)."""
        return {"state": self.supervisor.state, "preset": self.run_info.get("preset"),
                "limits": asdict(self.supervisor.limits)}

    def _cmd_quit(self) -> dict[str, Any]:
        self.quit = True
        return {}

    def _causes_present(self) -> list[str]:
        causes = []
        if self.control["heartbeat_required"] and self._heartbeat_age() > self.heartbeat_timeout_s:
            causes.append("console heartbeat still missing")
        causes += self._equipment_causes()
        return causes

    # -- the cycle ----------------------------------------------------------------------

    def run(self) -> None:
        """Cycle until told to quit; the loop's error boundary."""
        try:
            self.backend.open()
            self.conn.send(("opened", {}))  # the server's start() waits for this or a fault
            self._cycles()
        except BaseException as exc:  # noqa: BLE001 - the loop's one catch-all boundary
            self._fault(exc)
            raise
        finally:
            self._torque_off()
            self.backend.close()

    def _cycles(self) -> None:
        poll_every = 64 if self.afap else 1
        spin_ns = round(self.rig.realtime.spin_us * 1000)  # rig realtime.spin_us, see sleep_until
        deadline = now_ns() + self.period_ns
        previous_wake = deadline - self.period_ns
        lateness_us = 0.0
        between_cycles = getattr(self.backend, "between_cycles", None)  # EtherCAT: its AL state read
        while not self.quit:
            if self.afap and not self.recording:
                # nothing to simulate between runs: wait for a command instead of
                # stepping the plant, so that a run starts from the same state every time
                if self.conn.poll(0.01):
                    self._receive()
                continue
            if not self.afap:
                sleep_until(deadline, spin_ns)
            wake = now_ns()
            if not self.afap:
                lateness_us = (wake - deadline) / 1000.0
                if wake - previous_wake > 1.5 * self.period_ns:
                    self.overruns += 1
                previous_wake = wake
            self.cycle(wake, lateness_us)
            if between_cycles is not None:
                between_cycles()  # after the cycle's frame, so that it never delays one
            if self.loop_cycle % poll_every == 0 and not self.orphaned and self.conn.poll():
                self._receive()
            deadline += self.period_ns
            if not self.afap and now_ns() > deadline:  # more than a period behind: skip, count
                self.overruns += 1
                deadline = now_ns() + self.period_ns

    def cycle(self, wake_ns: int, lateness_us: float) -> None:
        """One cycle of the bench: read -> chain -> watch -> apply -> write -> publish.

        Written flat on purpose (as `Pid.update`): it runs every period, and each call,
        attribute lookup and allocation shows in the cycle's cost, which
        benchmarks/bench_runtime.py measures beside a single-function floor."""
        s, sup, chain = self.sensors, self.supervisor, self.chain
        run_cycle = self.run_cycle
        if self.faults_pending:
            self._tick_faults(run_cycle * self.period_s)
        self.backend.read(s)
        twist = s.motor_position_rad - s.load_position_rad
        t = run_cycle * self.period_s
        if sup.state == RUNNING:
            tau_m, tau_l = chain.step(t, s, self.row)
            if t >= chain.duration_s:
                self._stop("duration reached")
        else:
            tau_m = tau_l = 0.0
        if self.afap:
            gap_s = None  # no wall clock to judge: heartbeat and loop timing are off
        else:
            slots = self.control.slots  # [0] the last heartbeat (monotonic s), [1] required
            if slots[1] and time.monotonic() - slots[0] > self.heartbeat_timeout_s:
                self._heartbeat_lost(t)
            previous_ns = self.previous_wake_ns
            gap_s = None if previous_ns is None else (wake_ns - previous_ns) * 1e-9
        self.previous_wake_ns = wake_ns
        if sup.state != IDLE:
            sup.watch(run_cycle, t, s, twist, gap_s, chain is not None and chain.is_position, self.row)
        first = sup.first_trip
        tau_m, tau_l = sup.apply(run_cycle, t, s.motor_velocity_rad_s, s.load_velocity_rad_s,
                                 twist, tau_m, tau_l)
        if sup.first_trip is not first:
            self._event("trip", sup.first_trip.describe(), self._trip_data(sup.first_trip))
        if sup.torque_on != self.enabled:
            self._set_enabled(sup.torque_on)
        self.backend.write(tau_m, tau_l)
        if self.recording:  # publish: one row of every signal into the ring
            row = self.row
            row[ch.CYCLE] = run_cycle
            row[ch.TIME] = t
            row[ch.MOTOR_POS] = s.motor_position_rad
            row[ch.MOTOR_VEL] = s.motor_velocity_rad_s
            row[ch.MOTOR_CMD] = tau_m
            row[ch.MOTOR_TQ] = s.motor_torque_nm
            row[ch.LOAD_POS] = s.load_position_rad
            row[ch.LOAD_VEL] = s.load_velocity_rad_s
            row[ch.LOAD_CMD] = tau_l
            row[ch.LOAD_TQ] = s.load_torque_nm
            row[ch.TWIST] = twist
            row[ch.SAFETY_STATE] = state = sup.state
            row[ch.LATENESS] = lateness_us
            row[ch.OVERRUNS] = self.overruns
            row[ch.BUS_OK] = 1.0 if s.bus_ok else 0.0
            row[ch.COMPUTE] = (now_ns() - wake_ns) / 1000.0
            if not self.ring.push(row):
                self._ring_full()
            self.run_cycle = run_cycle + 1
            if not sup.torque_on and (state == IDLE or state == TRIPPED):
                ended_by = self.coast.over(s)  # torque off: the run ends once the bench is at rest
                if ended_by is not None:
                    self._run_ended(ended_by)
        self.loop_cycle = loop_cycle = self.loop_cycle + 1
        if loop_cycle % SNAPSHOT_EVERY == 0:
            self._snapshot(s, twist, t)

    def _ring_full(self) -> None:
        if self.afap:  # no deadline to keep: wait for the forwarder, drop nothing
            while not self.ring.push(self.row):
                time.sleep(0.0005)
        else:
            self.ring.note_dropped()

    # -- helpers (not per cycle) ---------------------------------------------------------

    def run_time(self) -> float:
        return self.run_cycle * self.period_s

    def _heartbeat_age(self) -> float:
        # an injected heartbeat loss (at_s): the console's last heartbeat counts as given then
        last_s = self.control.slots[0] if self.heartbeat_lost_since is None else self.heartbeat_lost_since
        return time.monotonic() - last_s

    def _heartbeat_lost(self, t: float) -> None:
        if self.supervisor.state == IDLE or self.supervisor.state == TRIPPED:
            return
        if self.rig.on_console_loss == "continue" and self.chain and self.chain.preset.allow_console_loss:
            return
        age = self._heartbeat_age()
        self.supervisor.trip("console_heartbeat", age, self.heartbeat_timeout_s, t, self.run_cycle)

    def _stop(self, why: str) -> None:
        s = self.sensors
        self.supervisor.request_stop(s.motor_velocity_rad_s, s.load_velocity_rad_s)
        self._event("stop", why, {})

    def _run_ended(self, ended_by: str) -> None:
        sup = self.supervisor
        self.recording = False
        trips = [t.record() for t in ([sup.first_trip] if sup.first_trip else []) + sup.consequential]
        info = {**self.run_info, "cycles": self.run_cycle, "duration_s": self.run_time(),
                "tripped": sup.state == TRIPPED, "trips": trips, "overruns": self.overruns,
                "dropped": self.ring.dropped(), "end": self._end_state(ended_by),
                "ring_written": self.ring.write_count()}  # where this run's rows end in the ring
        self._event("end", "run ended" + (" (tripped)" if info["tripped"] else ""), {"tripped": info["tripped"]})
        self.loop_faults.clear()  # scheduled faults belong to the run; active ones stay until cleared
        if self.injector is not None:
            self.injector.scheduled.clear()
        if not self.orphaned:
            self.conn.send(("ended", info))
        if self.exit_when_idle or self.orphaned:
            self.quit = True

    def _end_state(self, ended_by: str) -> dict[str, Any]:
        """How the run ended: at rest or by the coasting time limit, torque off, the speeds
        measured, and on the simulator the plant's own (a sensor fault falsifies the measured)."""
        s = self.sensors
        end: dict[str, Any] = {"by": ended_by, "coast_s": self.coast.coast_s, "torque_on": self.supervisor.torque_on,
                               "motor_velocity_rad_s": s.motor_velocity_rad_s,
                               "load_velocity_rad_s": s.load_velocity_rad_s, "readings_fresh": s.bus_ok}
        plant = getattr(self.backend, "plant", None)  # SimBackend.plant (through a FaultInjector too)
        if plant is not None:
            end["plant"] = {"motor_velocity_rad_s": plant.motor_velocity_rad_s,
                            "load_velocity_rad_s": plant.load_velocity_rad_s}
        return end

    def _event(self, kind: str, text: str, data: dict[str, Any]) -> None:
        self.events.push(Event(self.run_cycle, self.run_time(), kind, text, data))

    def _set_enabled(self, on: bool) -> None:
        (self.backend.enable if on else self.backend.disable)()
        self.enabled = on
        if not on:
            self.coast.begin(already_at_rest=self.supervisor.stopped_at_rest)

    def _torque_off(self) -> None:
        try:
            self.backend.disable()
        finally:
            self.enabled = False

    def _snapshot(self, s: Sensors, twist: float, t: float) -> None:
        c = self.control
        c["state"] = self.supervisor.state
        c["loop_cycle"] = self.loop_cycle
        c["run_time_s"] = t
        c["run_duration_s"] = self.chain.duration_s if self.chain else 0.0
        c["motor_position_rad"] = s.motor_position_rad
        c["motor_velocity_rad_s"] = s.motor_velocity_rad_s
        c["load_position_rad"] = s.load_position_rad
        c["load_velocity_rad_s"] = s.load_velocity_rad_s
        c["twist_rad"] = twist
        c["torque_on"] = 1.0 if self.supervisor.torque_on else 0.0
        c["alive_s"] = time.monotonic()

    def _fault(self, exc: BaseException) -> None:
        """Exception in the loop: torque off first, then tell everyone."""
        try:
            self._torque_off()
        finally:
            text = "".join(traceback.format_exception_only(type(exc), exc)).strip()
            self.supervisor.trip("internal_fault", 1.0, 0.0, self.run_time(), self.run_cycle)
            self._event("fault", f"torque off: {text}", {"error": text})
            try:
                self.conn.send(("fault", text))
            except OSError:
                pass
