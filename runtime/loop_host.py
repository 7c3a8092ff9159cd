"""The runtime: one loop process, its shared memory, and one forwarder per run.

`Runtime` is used by headless runs directly and by `python -m runtime serve`,
which puts the command socket in front of it (`serve`). Safety lives in the loop
process; this side only relays commands, heartbeats and status.
"""

from __future__ import annotations

import collections
import contextlib
import multiprocessing as mp
import threading
import time
from concurrent.futures import CancelledError, Future
from concurrent.futures import TimeoutError as FutureTimeout
from pathlib import Path
from typing import Any

from runtime.channels import CHANNELS
from runtime.config.load import Experiment
from runtime.config.schema import Rig
from runtime.config.schema import console_detach_policy
from runtime.errors import BackendError, CommandRefused, MotionbenchError
from runtime.experiment import build_chain
from runtime.interlock_table import TableInputs, interlock_rows, trip_words
from runtime.livestatus import LiveStatus
from runtime.safety.supervisor import EffectiveLimits
from runtime.loop.control import ControlBlock
from runtime.loop.process import LoopSpec, loop_main
from runtime.run_record import (RunRecord, check_save_folder, other_plant_refusal, recording_properties,
                                 unused_save_path)
from runtime.safety.supervisor import STATE_NAMES
from runtime.telemetry.blueprint import warm_up_layout
from runtime.telemetry.events import Event, EventRing
from runtime.telemetry.forwarder import Forwarder, ForwarderConfig
from runtime.telemetry.ring import SignalRing
from runtime.worker import DesignWorker, summary_job

# the longest a start may take to answer: the loop receives the chain (ILC: megabytes) and
# arms the supervisor; generous, for a busy machine
START_TIMEOUT_S = 30.0
# the longest the loop process may take to report that it is ready (its interpreter and
# imports, then the plant backend's bring-up); a loaded 2-core machine needs far more than
# an idle one, and a readiness report ends the wait at once
READY_TIMEOUT_S = 120.0
# the longest the end of a run may take to complete its recording after the loop's "ended"
# (the forwarder drains the ring and flushes the file)
FINISH_TIMEOUT_S = 120.0


_SNAPSHOT_CHANNELS = {"motor_position_rad": "motor.position_rad", "motor_velocity_rad_s": "motor.velocity_rad_s",
                      "load_position_rad": "load.position_rad", "load_velocity_rad_s": "load.velocity_rad_s",
                      "twist_rad": "shaft.twist_rad"}
"""The loop's live snapshot slots as channels: the interlock table's values between runs."""


class Runtime:
    """Owns the loop process and relays commands to it.

    Args:
        rig: the bench the loop process drives.
        as_fast_as_possible: step the cycle without waiting for deadlines (simulator only).
        realtime: try SCHED_FIFO, affinity, mlockall (ignored as fast as possible).
        exit_when_idle: the loop process ends after its first run (headless).
        seed: simulator noise seed, overriding the rig's.
    """

    def __init__(self, rig: Rig, *, as_fast_as_possible: bool = False, realtime: bool = True,
                 exit_when_idle: bool = False, seed: int | None = None, ring_capacity: int = 1 << 16) -> None:
        if as_fast_as_possible and rig.backend != "sim":
            raise CommandRefused(f"rig {rig.name}: as fast as possible needs a simulated rig")
        self.rig = rig
        self.ring = SignalRing.create(CHANNELS, ring_capacity)
        self.events = EventRing.create(1024)
        self.control = ControlBlock.create()
        spec = LoopSpec(rig, self.ring.name, self.events.name, self.control.name,
                        as_fast_as_possible, realtime, exit_when_idle, seed)
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self.process = ctx.Process(target=loop_main, args=(spec, child), name="motionbench-loop", daemon=True)
        # the reply each sent command waits for, by number; a late reply finds none and is dropped
        self._awaited: dict[int, Future[tuple[bool, Any]]] = {}
        self._send_lock = threading.Lock()  # one message on the pipe at a time, held only to send
        self._sent = 0  # commands sent to the loop; the loop numbers its replies the same way
        self._call_lock = threading.Lock()
        self._start_lock = threading.Lock()  # one start in flight (check, chain build, send)
        self._run_lock = threading.Lock()  # guards run, forwarder and _starting against the pipe reader
        self._starting: RunRecord | None = None  # a start sent to the loop, not yet answered
        self._reader: threading.Thread | None = None
        self.realtime_report: dict[str, Any] = {}
        self.run: RunRecord | None = None
        self.forwarder: Forwarder | None = None
        self.fault: str | None = None
        self.log: list[str] = []  # events outside runs (e.g. reset), for status
        # every loop event seen, in the loop's order, as (kind, text): what happened, bounded
        self.history: collections.deque[tuple[str, str]] = collections.deque(maxlen=1000)
        self._events_lock = threading.Lock()  # the event ring has one reader at a time
        self._exited = threading.Event()  # the pipe reader is done (the loop process has gone)
        self.heartbeats_blocked = False  # fault injection: console heartbeats are not relayed
        self.console_present = False  # a console heartbeats; when it leaves, see console_left
        self.wall_clock = not as_fast_as_possible  # heartbeat and loop timing are judged (interlock table)
        self.result_on_end = not exit_when_idle  # a served run's result for the console (headless: its summary)
        self.latched_trips: dict[str, dict[str, Any]] = {}  # trip events since the last reset, by interlock
        self._trips_lock = threading.Lock()  # written by the drain thread, read by status calls
        self._result_lock = threading.Lock()  # one status call asks for an ended run's result
        self.worker = DesignWorker()  # the heavy work (previews, results) away from this GIL

    # -- lifecycle ---------------------------------------------------------------

    def start(self, timeout_s: float = READY_TIMEOUT_S) -> None:
        """Start the loop process and wait until it reports ready: its scheduling set up
        ("ready"), then its plant backend open ("opened")."""
        self.process.start()
        self.realtime_report = self._expect("ready", timeout_s, "report ready (interpreter started, "
                                            "shared memory attached, real-time scheduling set up)")
        # then the backend's bring-up (EtherCAT: seconds), so that a bus that does not come
        # up is this call's error, not a later start that waits behind it
        self._expect("opened", timeout_s, "open its plant backend")
        # the first recording's layout imports what rerun's converters use (pandas among
        # them: a second on a busy machine); done now, so that it never falls between a
        # start the loop has accepted and its reply, while the bench moves and a console
        # that waits for the reply cannot heartbeat
        warm_up_layout(CHANNELS)
        self._reader = threading.Thread(target=self._read_pipe, name="loop-pipe", daemon=True)
        self._reader.start()

    def _expect(self, wanted: str, timeout_s: float, what: str) -> dict[str, Any]:
        """The next message of the loop process during start-up, which must be `wanted`."""
        if not self._conn.poll(timeout_s):
            self.close()
            raise MotionbenchError(f"the loop process did not {what} within {timeout_s:g} s")
        try:
            kind, detail = self._conn.recv()
        except (EOFError, OSError):
            self.process.join(5.0)
            kind, detail = "exited", f"it exited (code {self.process.exitcode})"
        if kind == wanted:
            return detail
        self.process.join(5.0)
        self.close()
        raise BackendError(f"the loop process did not {what}: {detail}")

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop the loop process (torque off), end the run's recording, free the shared memory."""
        if self.process.is_alive():
            try:
                self._send(("quit",))
            except (OSError, EOFError):
                pass
            self.process.join(timeout_s)
            if self.process.is_alive():
                self.process.kill()
                self.process.join(timeout_s)
        reader = self._reader
        if reader is not None:  # it completes the last run's recording, then it stops
            reader.join(FINISH_TIMEOUT_S)
        if reader is not None and reader.is_alive():  # never unmap a ring it still reads
            self.log.append("the pipe reader did not finish; shared memory left mapped")
        else:
            if self.forwarder is not None:
                self.forwarder.stop()
                self.forwarder = None
            self.ring.close()
            self.events.close()
        self.worker.close()
        self.control.close()  # the owner's close also unlinks it
        self.ring.unlink()
        self.events.unlink()
        self._conn.close()

    # -- commands ----------------------------------------------------------------

    def call(self, kind: str, *args: Any, timeout_s: float = 5.0) -> dict[str, Any]:
        """Send one command to the loop and wait for its reply.

        A reply to an earlier command that timed out may still arrive; it is told apart by
        its number and dropped, never taken for this command's reply.

        Raises:
            CommandRefused: the loop refused; the message says why.
            MotionbenchError: the loop process is gone or did not answer.
        """
        with self._call_lock:  # ordinary commands one at a time; the E-stop skips it
            ok, result = self._exchange(kind, args, timeout_s)
        if not ok:
            raise CommandRefused(result)
        return result

    def send_estop(self, reason: str, block: bool = True) -> Future[tuple[bool, Any]] | None:
        """Send the E-stop without waiting for `call`'s lock (a start may hold it for
        seconds): the loop reads it at its next poll, behind at most the one ordinary
        command already in the pipe. Returns the future of its reply, (ok, result); with
        `block` False, None at once when another message is being sent just now.

        Raises:
            MotionbenchError: the loop process is not running.
        """
        if not self.process.is_alive():
            raise MotionbenchError(f"the loop process is not running ({self.fault or 'exited'})")
        sent = self._send(("estop", reason), block)
        return sent[1] if sent is not None else None

    def _exchange(self, kind: str, args: tuple, timeout_s: float) -> tuple[bool, Any]:
        if not self.process.is_alive():
            raise MotionbenchError(f"the loop process is not running ({self.fault or 'exited'})")
        if self._exited.is_set():
            raise MotionbenchError(f"the loop process exited before it answered {kind!r} "
                                   f"({self._death_info()['fault']})")
        number, reply = self._send((kind, *args))  # type: ignore[misc] # blocking: never None
        try:
            return reply.result(timeout=timeout_s)
        except FutureTimeout:
            self._awaited.pop(number, None)  # its reply, if it ever comes, is dropped
            raise MotionbenchError(f"the loop process did not answer {kind!r} within {timeout_s:g} s") from None

    def start_run(self, experiment: Experiment, save_path: Path | None = None,
                  connect_url: str | None = None) -> RunRecord:
        """Start an experiment, recording it to `save_path` and/or a live viewer.

        One start at a time: a second one while the first builds its chain or waits for the
        loop is refused. A refused start changes nothing: the running experiment keeps its
        forwarder, recording and limits, and no file is opened, truncated or deleted (the
        recording's file is created only once the loop has accepted; an existing file is
        never overwritten: the run records to a new name, said in `run.notes`)."""
        if not self._start_lock.acquire(blocking=False):
            raise CommandRefused(f"another start of an experiment is in flight; {experiment.preset.name} "
                                 "was not started (try again once it has been answered)")
        try:
            return self._start_run(experiment, save_path, connect_url)
        finally:
            self._start_lock.release()

    def _start_run(self, experiment: Experiment, save_path: Path | None, connect_url: str | None) -> RunRecord:
        if experiment.rig.backend != self.rig.backend:
            raise CommandRefused(f"preset {experiment.preset.name} is for a {experiment.rig.backend} rig; "
                                 f"this runtime drives {self.rig.name}")
        if self.rig.backend == "sim" and experiment.rig.plant != self.rig.plant:
            raise CommandRefused(other_plant_refusal(experiment, self.rig))
        if self.run is not None and not self.run.ended.is_set():
            raise CommandRefused(f"{self.run.experiment.preset.name} is still running; stop it first")
        run = RunRecord(experiment, None)
        run.save_path = unused_save_path(save_path, run.notes)
        check_save_folder(run.save_path)
        if self.result_on_end:
            self.worker.start()  # ready (python-control imported) by the first preview or the result
        # the designs (a robust synthesis, lifted ILC matrices) are done here, not in the loop
        # process: the loop keeps cycling (and the EtherCAT drives' watchdogs fed) meanwhile
        chain = build_chain(experiment)
        self.drain_events()
        with self._run_lock:
            self._starting = run
        try:
            self.call("start", experiment, chain, timeout_s=START_TIMEOUT_S)
        except MotionbenchError as error:
            with self._run_lock:
                self._starting = None  # the refused run never existed
            if not isinstance(error, CommandRefused):
                self._abandon_start()
            raise
        return self._accepted(run, connect_url)

    def _accepted(self, run: RunRecord, connect_url: str | None) -> RunRecord:
        """The loop runs `run`: its rows wait in the ring until this forwarder drains them."""
        try:
            forwarder = self._make_forwarder(run, connect_url)
        except Exception as exc:  # a run nobody records must not move the bench
            with self._run_lock:
                self._starting = None  # its end is an orphan's: rows and events discarded
            self._abandon_start()
            raise CommandRefused(f"{run.experiment.preset.name}: the recording could not be set up "
                                 f"({type(exc).__name__}: {exc}); the run was aborted") from exc
        forwarder.start()  # before the pipe reader can see it: it may stop it at once
        with self._run_lock:
            self.run, self.forwarder, run.forwarder, self._starting = run, forwarder, forwarder, None
            ended_meanwhile = run.end_info  # a short run may be over before its start returned
        if ended_meanwhile is not None or self._exited.is_set():
            self._finish_run(run, ended_meanwhile or self._death_info())
        return run

    def _abandon_start(self) -> None:
        """A start that got no answer may still begin later: abort it, so that a run the
        caller was told failed never moves the bench (refused when nothing runs)."""
        if self.process.is_alive():
            with contextlib.suppress(MotionbenchError):  # CommandRefused included: nothing to abort
                self.call("abort", timeout_s=START_TIMEOUT_S)

    def wait_run(self, timeout_s: float | None = None) -> RunRecord:
        """Block until the current run has ended and its recording is complete.

        Only the pipe reader ends a run (after the loop's "ended", or after the loop
        process went away without one), so an orderly end is never taken for a death."""
        run = self.run
        if run is None:
            raise CommandRefused("no run was started")
        if not run.ended.wait(timeout_s):
            raise MotionbenchError(f"the run {run.experiment.preset.name} did not end within {timeout_s:g} s")
        return run

    def heartbeat(self) -> None:
        """A console is alive: keep its session; from now on its silence trips the bench."""
        self.console_present = True
        if self.heartbeats_blocked:  # an injected heartbeat loss: the loop sees the console go silent
            return
        self.control["heartbeat_s"] = time.monotonic()
        self.control["heartbeat_required"] = 1.0

    def release_console(self) -> None:
        """No console session to watch any more (headless, or a deliberate detach at rest)."""
        self.control["heartbeat_required"] = 0.0

    def console_left(self) -> None:
        """The last console has gone. A run that moves the bench still needs its heartbeat
        (its silence trips the run, per on_console_loss); at rest, or once that run has
        ended, nobody is watched, so later starts and resets need no heartbeat."""
        self.console_present = False
        run = self.run
        if not self.heartbeats_blocked and (run is None or run.ended.is_set()):
            self.release_console()

    def status(self) -> dict[str, Any]:
        snap = self.control.snapshot()
        run = self.run
        alive = self.process.is_alive()
        # a dead loop's last snapshot may say "running": the state is the process's then
        state = STATE_NAMES.get(int(snap["state"]), "unknown") if alive else "loop_dead"
        status = {"state": state, "rig": self.rig.name,
                  "period_s": self.rig.period_s,
                  "loop_alive": alive, "fault": self.fault if alive else self._death_info()["fault"],
                  "realtime": self.realtime_report, "live": snap, "log": self.log[-20:],
                  "on_console_detach": console_detach_policy(run.experiment.preset if run else None, self.rig)}
        if run is not None:
            status["run"] = {"preset": run.experiment.preset.name, "ended": run.ended.is_set(),
                             "save": str(run.save_path) if run.save_path else None, "notes": run.notes,
                             **run.info}
            if run.ended.is_set() and self.result_on_end:  # the summary's numbers, computed after the end
                status["run"]["result"] = self._result_of(run)
            if run.live is not None:
                status.update(run.live.as_status())
        forwarder = self.forwarder
        status["recording"] = {"save": str(run.save_path) if run is not None and run.save_path else None,
                               "viewer_url": forwarder.viewer_url if forwarder is not None else None,
                               "forwarding": forwarder is not None}
        # the runtime's own heartbeat for the console: the loop's cycle counter and how old
        # its last snapshot is; a console that sees age_s grow (or the counter stand) shows
        # the runtime as stalled or gone
        status["runtime_heartbeat"] = {"loop_cycle": int(snap["loop_cycle"]),
                                       "age_s": max(0.0, time.monotonic() - snap["alive_s"]) if snap["alive_s"] else None,
                                       "loop_alive": alive}
        status.update(self._interlock_status(snap, state))
        return status

    def _interlock_status(self, snap: dict[str, float], state: str) -> dict[str, Any]:
        """`interlocks` (every one of docs/safety.md, runtime.interlock_table) and `trips`
        (this latch's, first first, with words and units) for the status reply."""
        run = self.run
        exp = run.experiment if run is not None else None
        limits = EffectiveLimits.of(exp.rig.limits, exp.preset.safety) if exp else EffectiveLimits.of(self.rig.limits)
        with self._trips_lock:
            tripped = dict(self.latched_trips) if state == "tripped" else {}
        if run is not None and run.ended.is_set() and state == "tripped":
            tripped.update({t["interlock"]: t for t in run.info.get("trips") or () if isinstance(t, dict)})
        live = run.live.latest() if run is not None and run.live is not None else {}
        signals = {**{ch: snap.get(slot) for slot, ch in _SNAPSHOT_CHANNELS.items()}, **live}
        age = time.monotonic() - snap["heartbeat_s"] if snap.get("heartbeat_required") else None
        table = TableInputs(limits, exp.preset.kind if exp else None, signals, tripped, age,
                            self.wall_clock, self.rig.period_s)
        trips = sorted(tripped.values(), key=lambda t: (t.get("cycle", 0), t.get("time_s", 0.0)))
        return {"interlocks": interlock_rows(table),
                "trips": [{**t, "words": trip_words(t)} for t in trips]}

    def inject(self, kind: str, axis: str = "motor", value: float | None = None, at_s: float | None = None,
               duration_s: float | None = None) -> dict[str, Any]:
        """Inject a fault (runtime/backends/faults.py); heartbeat_loss here, the rest in the loop.

        Raises:
            CommandRefused: the fault is not valid or cannot be injected now.
        """
        from runtime.backends.faults import make_fault

        spec = make_fault(kind, axis, value, at_s, duration_s)
        if spec.kind != "heartbeat_loss" or spec.at_s is not None:  # a loss at at_s: the loop's clock
            return self.call("inject", spec.kind, spec.axis, value, at_s, duration_s)
        self.heartbeats_blocked = True
        self.control["heartbeat_required"] = 1.0  # watched from now on, console or not
        self.log.append("inject: heartbeat_loss (console heartbeats no longer relayed)")
        return {"injected": spec.describe()}

    def clear_faults(self) -> dict[str, Any]:
        """End every injected fault; heartbeats are relayed again."""
        self.heartbeats_blocked = False
        return self.call("clear_faults")

    # -- internals -------------------------------------------------------------------

    def _send(self, message: tuple, block: bool = True) -> tuple[int, Future[tuple[bool, Any]]] | None:
        """Send one command; returns its number and the future its reply will complete
        (None when not `block`ing and another message is being sent)."""
        reply: Future[tuple[bool, Any]] = Future()
        if not self._send_lock.acquire(blocking=block):
            return None
        try:
            number = self._sent + 1
            self._awaited[number] = reply
            try:
                self._conn.send(message)
            except BaseException:
                self._awaited.pop(number, None)
                raise
            self._sent = number
        finally:
            self._send_lock.release()
        return number, reply

    def _reply_arrived(self, number: int, ok: bool, result: Any) -> None:
        reply = self._awaited.pop(number, None)
        if reply is None or reply.cancelled():  # its caller gave up waiting
            self.log.append(f"late reply to an abandoned command dropped ({'ok' if ok else result})")
        else:
            reply.set_result((ok, result))

    def _fail_awaited(self, why: str) -> None:
        """No reply will come any more: every command still waiting fails now, not at its timeout."""
        while self._awaited:
            _, reply = self._awaited.popitem()
            if not reply.done():
                reply.set_exception(MotionbenchError(f"the loop process is not running ({why})"))

    def _read_pipe(self) -> None:
        """Dispatch what the loop sends: replies, the end of a run, a fault. The only
        place a run ends: after "ended", or when the loop process has gone without one."""
        while True:
            try:
                kind, *payload = self._conn.recv()
            except (EOFError, OSError):
                break
            if kind == "reply":
                self._reply_arrived(payload[0], payload[1], payload[2])
            elif kind == "ended":
                self._on_ended(payload[0])
            elif kind == "fault":
                self.fault = payload[0]
                self.log.append(f"loop fault: {payload[0]}")
            elif kind == "exited":
                break
        with self._run_lock:
            self._exited.set()
            run = self.run if self.run is not None and self.run.forwarder is not None else None
        self._fail_awaited(self.fault or "exited")
        if run is not None and run.end_info is None:
            self.process.join(5.0)  # for its exit code
            self._finish_run(run, self._death_info())

    def _death_info(self) -> dict[str, Any]:
        code = self.process.exitcode
        why = self.fault or ("loop process exited" if code == 0 else f"loop process died (exit code {code})")
        return {"tripped": True, "trips": [], "fault": why}

    def _on_ended(self, info: dict[str, Any]) -> None:
        with self._run_lock:
            run = self._starting or self.run
            if run is None or run.end_info is not None:
                run = None  # the end of a start that was abandoned: its rows belong to no run
            else:
                run.end_info = info
            deferred = run is not None and run is self._starting  # _accepted finishes it
        if run is None:
            self._discard_orphan(info)
        elif not deferred:
            self._finish_run(run, info)

    def _discard_orphan(self, info: dict[str, Any]) -> None:
        """Rows and events of a run nobody records (an abandoned start), up to its end."""
        left = int(info.get("ring_written", 0)) - self.ring.read_count()
        if left > 0:
            self.ring.read_available(left)
        self.drain_events()

    def _finish_run(self, run: RunRecord, info: dict[str, Any]) -> None:
        with self._run_lock:  # the pipe reader and _accepted may both get here: one finishes
            if run.finishing:
                return
            run.finishing = True
        forwarder = run.forwarder
        if forwarder is not None and info.get("fault"):  # the loop could not record this itself
            forwarder.drain_once()
            last = run.rows.last_row
            cycle, t = (int(last[0]), float(last[1])) if last is not None else (0, 0.0)
            forwarder.note(Event(cycle, t, "fault", f"run ended: {info['fault']}", {"error": info["fault"]}))
        if forwarder is not None:
            forwarder.stop()  # drains every row and event left, completes the file
        with self._run_lock:
            if self.forwarder is forwarder:
                self.forwarder = None
        run.forwarder = None
        run.info.update(info)
        if not self.console_present and not self.heartbeats_blocked:
            self.release_console()  # the console left during the run: nobody to watch now
        run.ended.set()

    def _result_of(self, run: RunRecord) -> dict[str, Any]:
        """The ended run's result, asked of the design worker at the first status after the
        end; `{"computing": True}` until it is there. In this process it held the GIL for
        seconds, and the server's event loop, the console's heartbeat with it, waited."""
        with self._result_lock:
            if run.result is None and run.result_job is None:
                rows = run.rows.shared_path()
                job = self.worker.submit(summary_job, run.experiment, dict(run.info), run.save_path, rows,
                                         self.realtime_report)
                run.result_job = job  # the record, and its row file with it, lives until the job is done
                job.add_done_callback(lambda done: self._result_done(run, done))
        return run.result or {"computing": True}

    @staticmethod
    def _result_done(run: RunRecord, job: Future[Any]) -> None:
        try:
            result = job.result()
        except CancelledError:
            result = {"error": "the run's result was not computed (the runtime is closing)"}
        except Exception as exc:  # noqa: BLE001 - boundary: whatever the worker raised, said in the result
            result = {"error": f"the run's result could not be computed ({type(exc).__name__}: {exc})"}
        run.result = result
        run.result_job = None  # the job's callback holds the record: no cycle keeps its row file open

    def drain_events(self) -> None:
        """Take the loop's events that no run records (between runs) into log and history.
        Call only while no run records: then nothing else reads the event ring."""
        with self._events_lock:
            self._log_events(self.events.read_available())

    def _make_forwarder(self, run: RunRecord, connect_url: str | None) -> Forwarder:
        exp = run.experiment
        config = ForwarderConfig(save_path=run.save_path, connect_url=connect_url,
                                 recording_id=None, properties=recording_properties(exp))
        forwarder = Forwarder(self.ring, self.events, config, exp.rig.period_s)
        forwarder.add_listener(run.rows.append, self._log_events)
        run.live = LiveStatus(exp)
        forwarder.add_listener(run.live.on_rows, run.live.on_events)
        return forwarder

    def _log_events(self, events: list[Event]) -> None:
        with self._trips_lock:
            for e in events:  # the latch's trips for the interlock table; a reset clears the latch
                if e.kind == "reset":
                    self.latched_trips.clear()
                elif e.kind in ("trip", "estop") and e.data.get("interlock"):  # at rest an E-stop has no trip event
                    self.latched_trips.setdefault(str(e.data["interlock"]), dict(e.data))
        self.log.extend(e.text for e in events)
        self.history.extend((e.kind, e.text) for e in events)
        del self.log[:-200]  # the status shows the last 20; the server keeps a bounded tail
