"""The runtime: one loop process, its shared memory, and one forwarder per run.

`Runtime` is used by headless runs directly and by `python -m runtime serve`,
which puts the command socket in front of it (`serve`). Safety lives in the loop
process; this side only relays commands, heartbeats and status.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import subprocess
import threading
import time
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import runtime
from runtime.channels import CHANNELS
from runtime.config.load import Experiment
from runtime.config.schema import Rig
from runtime.errors import BackendError, CommandRefused, MotionbenchError
from runtime.experiment import build_chain
from runtime.livestatus import LiveStatus
from runtime.loop.control import ControlBlock
from runtime.loop.process import LoopSpec, loop_main
from runtime.safety.supervisor import STATE_NAMES
from runtime.telemetry.events import Event, EventRing
from runtime.telemetry.forwarder import Forwarder, ForwarderConfig
from runtime.telemetry.ring import SignalRing

# the longest a start may take to answer: the loop receives the chain (ILC: megabytes) and
# arms the supervisor; generous, for a busy machine
START_TIMEOUT_S = 30.0


@dataclass
class RunRecord:
    """What a run left behind: the loop's account and every recorded row."""

    experiment: Experiment
    save_path: Path | None
    info: dict[str, Any] = field(default_factory=dict)
    blocks: list[np.ndarray] = field(default_factory=list)
    ended: threading.Event = field(default_factory=threading.Event)
    live: LiveStatus | None = None  # decimated view for consoles (runtime.livestatus)

    def signals(self) -> dict[str, np.ndarray]:
        rows = np.concatenate(self.blocks) if self.blocks else np.zeros((0, len(CHANNELS)))
        return {name: rows[:, i] for i, name in enumerate(CHANNELS)}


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
        self._sent = 0  # commands sent to the loop; the loop numbers its replies the same way
        # the reply each sent command waits for, by number; a late reply finds none and is dropped
        self._awaited: dict[int, Future[tuple[bool, Any]]] = {}
        self._send_lock = threading.Lock()  # one message on the pipe at a time, held only to send
        self._call_lock = threading.Lock()  # ordinary commands one at a time; the E-stop skips it
        self.realtime_report: dict[str, Any] = {}
        self.run: RunRecord | None = None
        self.forwarder: Forwarder | None = None
        self.fault: str | None = None
        self.log: list[str] = []  # events outside runs (e.g. reset), for status
        self._exited = threading.Event()
        self.heartbeats_blocked = False  # fault injection: console heartbeats are not relayed

    # -- lifecycle ---------------------------------------------------------------

    def start(self, timeout_s: float = 30.0) -> None:
        """Start the loop process and wait until it has set up its scheduling."""
        self.process.start()
        if not self._conn.poll(timeout_s):
            self.close()
            raise MotionbenchError(f"the loop process did not come up within {timeout_s} s")
        kind, report = self._conn.recv()
        self.realtime_report = report
        # then the backend's bring-up (EtherCAT: seconds), so that a bus that does not come
        # up is this call's error, not a later start that waits behind it
        if not self._conn.poll(timeout_s):
            self.close()
            raise MotionbenchError(f"the plant backend did not come up within {timeout_s} s")
        kind, detail = self._conn.recv()
        if kind != "opened":
            self.process.join(5.0)
            self.close()
            raise BackendError(f"the plant backend did not come up: {detail}")
        threading.Thread(target=self._read_pipe, name="loop-pipe", daemon=True).start()

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop the loop process (torque off), the forwarder, and free the shared memory."""
        if self.process.is_alive():
            try:
                self._send(("quit",))
            except (OSError, EOFError):
                pass
            self.process.join(timeout_s)
            if self.process.is_alive():
                self.process.kill()
                self.process.join(timeout_s)
        if self.forwarder is not None:
            self.forwarder.stop()
            self.forwarder = None
        for shm in (self.ring, self.events, self.control):
            shm.close()
        self.ring.unlink()
        self.events.unlink()

    # -- commands ----------------------------------------------------------------

    def call(self, kind: str, *args: Any, timeout_s: float = 5.0) -> dict[str, Any]:
        """Send one command to the loop and wait for its reply.

        A reply to an earlier command that timed out may still arrive; it is told apart by
        its number and dropped, never taken for this command's reply.

        Raises:
            CommandRefused: the loop refused; the message says why.
            MotionbenchError: the loop process is gone or did not answer.
        """
        with self._call_lock:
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
        number, reply = self._send((kind, *args))  # type: ignore[misc] # blocking: never None
        try:
            return reply.result(timeout=timeout_s)
        except FutureTimeout:
            self._awaited.pop(number, None)  # its reply, if it ever comes, is dropped
            raise MotionbenchError(f"the loop process did not answer {kind!r} within {timeout_s:g} s") from None

    def start_run(self, experiment: Experiment, save_path: Path | None = None,
                  connect_url: str | None = None) -> RunRecord:
        """Start an experiment, recording it to `save_path` and/or a live viewer."""
        if experiment.rig.backend != self.rig.backend:
            raise CommandRefused(f"preset {experiment.preset.name} is for a {experiment.rig.backend} rig; "
                                 f"this runtime drives {self.rig.name}")
        if self.run is not None and not self.run.ended.is_set():
            raise CommandRefused(f"{self.run.experiment.preset.name} is still running; stop it first")
        # the designs (a robust synthesis, lifted ILC matrices) are done here, not in the loop
        # process: the loop keeps cycling (and the EtherCAT drives' watchdogs fed) meanwhile
        chain = build_chain(experiment)
        self._drain_stale_events()
        run, previous = RunRecord(experiment, save_path), self.run
        forwarder = self.forwarder = self._make_forwarder(run, connect_url)
        forwarder.start()
        self.run = run
        try:
            self.call("start", experiment, chain, timeout_s=START_TIMEOUT_S)
        except MotionbenchError as error:
            if not isinstance(error, CommandRefused):
                self._abandon_start()
            # the pipe reader may have dropped the forwarder already (the loop died meanwhile)
            forwarder.stop()
            self.forwarder, self.run = None, previous  # the refused run never existed
            if save_path is not None:
                save_path.unlink(missing_ok=True)
            raise
        return run

    def _abandon_start(self) -> None:
        """A start that got no answer may still begin later: abort it, so that a run the
        caller was told failed never moves the bench (refused when nothing runs)."""
        if self.process.is_alive():
            with contextlib.suppress(MotionbenchError):  # CommandRefused included: nothing to abort
                self.call("abort", timeout_s=START_TIMEOUT_S)

    def wait_run(self, timeout_s: float | None = None) -> RunRecord:
        """Block until the current run has ended and its recording is complete."""
        run = self.run
        if run is None:
            raise CommandRefused("no run was started")
        while not run.ended.wait(0.1):
            if timeout_s is not None and (timeout_s := timeout_s - 0.1) <= 0:
                raise MotionbenchError("the run did not end in time")
            if not self.process.is_alive() and not run.ended.is_set():
                self._finish_run({"tripped": True, "trips": [], "fault": self.fault or "loop process died"})
        return run

    def heartbeat(self) -> None:
        """A console is alive: keep its session; from now on its silence trips the bench."""
        if self.heartbeats_blocked:  # an injected heartbeat loss: the loop sees the console go silent
            return
        self.control["heartbeat_s"] = time.monotonic()
        self.control["heartbeat_required"] = 1.0

    def release_console(self) -> None:
        """No console session to watch any more (headless, or a deliberate detach at rest)."""
        self.control["heartbeat_required"] = 0.0

    def status(self) -> dict[str, Any]:
        snap = self.control.snapshot()
        run = self.run
        status = {"state": STATE_NAMES.get(int(snap["state"]), "unknown"), "rig": self.rig.name,
                  "period_s": self.rig.period_s,
                  "loop_alive": self.process.is_alive(), "fault": self.fault,
                  "realtime": self.realtime_report, "live": snap, "log": self.log[-20:]}
        if run is not None:
            status["run"] = {"preset": run.experiment.preset.name, "ended": run.ended.is_set(),
                             "save": str(run.save_path) if run.save_path else None, **run.info}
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
                                       "loop_alive": self.process.is_alive()}
        return status

    def inject(self, kind: str, axis: str = "motor", value: float | None = None, at_s: float | None = None,
               duration_s: float | None = None) -> dict[str, Any]:
        """Inject a fault (runtime/backends/faults.py); heartbeat_loss here, the rest in the loop.

        Raises:
            CommandRefused: the fault is not valid or cannot be injected now.
        """
        from runtime.backends.faults import make_fault

        spec = make_fault(kind, axis, value, at_s, duration_s)
        if spec.kind != "heartbeat_loss":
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
        """Dispatch what the loop sends: replies, the end of a run, a fault."""
        while True:
            try:
                kind, *payload = self._conn.recv()
            except (EOFError, OSError):
                break
            if kind == "reply":
                self._reply_arrived(payload[0], payload[1], payload[2])
            elif kind == "ended":
                self._finish_run(payload[0])
            elif kind == "fault":
                self.fault = payload[0]
                self.log.append(f"loop fault: {payload[0]}")
            elif kind == "exited":
                break
        self._exited.set()
        self._fail_awaited(self.fault or "exited")
        if self.run is not None and not self.run.ended.is_set():
            self._finish_run({"tripped": True, "trips": [], "fault": self.fault or "loop process exited"})

    def _finish_run(self, info: dict[str, Any]) -> None:
        run, forwarder = self.run, self.forwarder
        if run is None or run.ended.is_set():
            return
        if forwarder is not None and info.get("fault"):  # the loop could not record this itself
            forwarder.drain_once()
            last = run.blocks[-1][-1] if run.blocks and len(run.blocks[-1]) else None
            cycle, t = (int(last[0]), float(last[1])) if last is not None else (0, 0.0)
            forwarder.note(Event(cycle, t, "fault", f"run ended: {info['fault']}", {"error": info["fault"]}))
        if forwarder is not None:
            forwarder.stop()  # drains every row and event left, completes the file
            self.forwarder = None
        run.info.update(info)
        run.ended.set()

    def _drain_stale_events(self) -> None:
        for event in self.events.read_available():
            self.log.append(event.text)

    def _make_forwarder(self, run: RunRecord, connect_url: str | None) -> Forwarder:
        exp = run.experiment
        config = ForwarderConfig(save_path=run.save_path, connect_url=connect_url,
                                 recording_id=None, properties=_recording_properties(exp))
        forwarder = Forwarder(self.ring, self.events, config, exp.rig.period_s)
        forwarder.add_listener(run.blocks.append, lambda events: self.log.extend(e.text for e in events))
        run.live = LiveStatus(exp)
        forwarder.add_listener(run.live.on_rows, run.live.on_events)
        return forwarder


def _recording_properties(exp: Experiment) -> dict[str, dict[str, str]]:
    """What the recording carries about its run (DESIGN section 6)."""
    parameters = {path: str(value) for path, value in exp.overrides}
    return {"preset": {"name": exp.preset.name, "file": str(exp.preset_path), "yaml": exp.preset_text},
            "rig": {"name": exp.rig.name, "file": str(exp.rig_path), "yaml": exp.rig_text},
            "code": {"version": runtime.__version__, "commit": _git_commit()},
            "parameters": {"values": exp.preset.model_dump_json(), **parameters}}


def _git_commit() -> str:
    root = Path(runtime.__file__).resolve().parents[1]
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=2)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"
