"""The loop's safety commands and hooks: fault injection, the causes that block a
reset, a lost server, the data of a trip event. A mixin of `cycle.Loop`, kept apart so
that the cycle module stays about the cycle; it runs in the loop process, between
cycles (commands) or at the top of a cycle (`_tick_faults`, only while faults wait).
"""

from __future__ import annotations

import time
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

from runtime.backends.faults import FaultSpec, make_fault
from runtime.errors import CommandRefused
from runtime.safety.interlocks import error_code_words
from runtime.safety.supervisor import IDLE, RUNNING, TRIPPED

if TYPE_CHECKING:
    from runtime.loop.cycle import Loop


class SafetyCommands:
    """Methods of `Loop` (self is the Loop) for fault injection and the safety hooks."""

    def _cmd_inject(self: Loop, kind: str, axis: str = "motor", value: float | None = None,
                    at_s: float | None = None, duration_s: float | None = None) -> dict[str, Any]:
        """Inject a fault (runtime/backends/faults.py) now or at run time `at_s`."""
        spec = make_fault(kind, axis, value, at_s, duration_s)
        if spec.kind == "heartbeat_loss" and spec.at_s is None:
            raise CommandRefused("heartbeat_loss without at_s is injected by the runtime server, not the loop")
        # between runs a fault with at_s is scheduled for the next run (run time starts at 0)
        now_s = self.run_time() if self.recording else -1.0
        if spec.kind == "heartbeat_loss":  # at run time at_s: the loop's clock, exact to the cycle
            if spec.at_s > now_s:
                self.loop_faults.append(spec)
            else:
                self._lose_heartbeat(spec)
        elif spec.kind == "unstable_gains":
            if spec.at_s is not None and spec.at_s > now_s:
                self.loop_faults.append(spec)
            elif self.chain is None or self.supervisor.state != RUNNING:
                raise CommandRefused("inject unstable_gains: no experiment is running (give at_s for the next run)")
            else:
                self._unstable_gains(spec)
        elif self.injector is None:
            raise CommandRefused("this backend has no fault injection layer")
        else:
            for started in self.injector.inject(spec, now_s):
                self._event("inject", started.describe(), {"kind": started.kind, "axis": started.axis,
                                                           "value": started.value})
        self.faults_pending = True
        return {"injected": spec.describe()}

    def _cmd_clear_faults(self: Loop) -> dict[str, Any]:
        if self.injector is not None:
            self.injector.clear()
        self.loop_faults.clear()
        self.heartbeat_lost_since = None
        self._event("inject", "every injected fault cleared", {})
        return {}

    def _unstable_gains(self: Loop, spec: FaultSpec) -> None:
        """Velocity-loop kp set to `value` beyond any tunable bound (a teaching fault)."""
        self.chain.velocity_law.set_gain("kp", spec.value)
        self._event("inject", spec.describe(), {"kind": spec.kind, "kp": spec.value})

    def _lose_heartbeat(self: Loop, spec: FaultSpec) -> None:
        """The console falls silent now: its heartbeats are ignored from here on, and its
        session is watched even where none was attached (headless); trips after the timeout."""
        self.heartbeat_lost_since = time.monotonic()
        self.control["heartbeat_required"] = 1.0
        self._event("inject", spec.describe(), {"kind": spec.kind})

    def _tick_faults(self: Loop, t: float) -> None:
        for spec in [f for f in self.loop_faults if f.at_s is not None and f.at_s <= t]:
            self.loop_faults.remove(spec)
            if spec.kind == "heartbeat_loss":
                self._lose_heartbeat(spec)
            elif self.chain is not None and self.supervisor.state == RUNNING:
                self._unstable_gains(spec)
        injector = self.injector
        if injector is not None and injector.busy:
            for started in injector.tick(t):
                self._event("inject", started.describe(), {"kind": started.kind, "axis": started.axis,
                                                           "value": started.value})
        self.faults_pending = bool(self.loop_faults) or (injector is not None and injector.busy)

    def _receive(self: Loop) -> None:
        """One command from the pipe; a closed pipe means the server died: safe stop, exit."""
        try:
            message = self.conn.recv()
        except (EOFError, OSError):
            self._server_lost()
            return
        self.handle(message)

    def _server_lost(self: Loop) -> None:
        if self.orphaned:
            return
        self.orphaned = True
        if self.supervisor.state in (IDLE, TRIPPED) and not self.supervisor.torque_on:
            self.quit = True
        else:
            self.supervisor.trip("server_lost", 1.0, 0.0, self.run_time(), self.run_cycle)

    def _trip_data(self: Loop, trip: Any) -> dict[str, Any]:
        data = trip.record()  # with the words of a drive fault's code
        if trip.interlock.startswith("oscillation") and self.chain is not None:
            pid = self.chain.velocity_law  # the gains that oscillated, flagged for the operator
            data["gains_flagged"] = {name: getattr(pid, name, None) for name in ("kp", "ki", "kd")}
        return data

    def _equipment_causes(self: Loop) -> list[str]:
        """Causes of a trip that are still present in this cycle's measurements."""
        s, causes = self.sensors, []
        for axis, code in (("motor", s.drive_fault_code), ("load", s.load_drive_fault_code)):
            if code:
                causes.append(f"{axis} drive still reports {error_code_words(code)}")
        if not s.bus_ok:
            causes.append("the bus data exchange is still incomplete")
        soft = self.supervisor.interlocks.soft
        if soft.outside(s.motor_position_rad) or soft.outside(s.load_position_rad):
            causes.append("an axis stands outside the position soft limits")
        return causes
