"""`motionbench serve`: the command socket in front of a long-lived Runtime.

Consoles attach and detach; the runtime and its loop process stay. Every command
gets a reply; refusals carry the reason.

Nothing a command waits for may delay the E-stop, so requests take one of four paths:

- the E-stop (the socket command and SIGUSR1) is sent to the loop by a thread of its own,
  past any ordinary command in flight (`Runtime.send_estop`), and its reply is awaited
  on the event loop: it reaches the loop within its next poll (one cycle) plus the pipe;
- heartbeats are answered on the event loop: two writes and one read of shared memory.
  The event loop's thread runs SCHED_RR 1 where allowed (runtime.ipc.priority), the
  threads relaying loop commands at nice -10, so a loaded machine does not hold the
  heartbeat's answer up (starvation is not absence; docs/safety.md);
- commands relayed to the loop (status, stop, reset, set, inject, the start itself) run in
  a pool of their own, each bounded by the Runtime's timeouts;
- work outside the process that may hang (reading a preset or the preset folder,
  reaching a viewer) runs in daemon threads (`OutsideWork`), each awaited with a
  timeout: a stuck one is answered with a refusal and never takes a thread the loop
  commands need, nor keeps SIGTERM from ending the server.
"""

from __future__ import annotations

import asyncio
import functools
import os
import signal
import stat
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, Callable, TypeVar

from runtime.config.load import list_presets, load_rig, presets_dir, resolve_path
from runtime.demo.host import DemoHost
from runtime.errors import CommandRefused, ConfigError, MotionbenchError, TelemetryError
from runtime.ipc.messages import (
    AnalyzeArgs,
    DemoArgs,
    EstopArgs,
    HeartbeatArgs,
    InjectArgs,
    Message,
    SetArgs,
    StartArgs,
    ViewerArgs,
)
from runtime.ipc.priority import HEARTBEAT_NICE, nice_thread, raise_heartbeat_thread
from runtime.ipc.protocol import Request, default_socket_path, parse_args
from runtime.ipc.status import checked_status, finite_for_the_wire
from runtime.ipc.socket_server import CommandServer
from runtime.presets import load_preset
from runtime.safety.supervisor import STATE_NAMES
from runtime.loop_host import Runtime
from runtime.telemetry.forwarder import DEFAULT_VIEWER_URL
from runtime.telemetry.viewer_probe import check_viewer

ESTOP_REPLY_TIMEOUT_S = 1.0
"""How long the E-stop's reply may take: the loop answers at its next poll (one cycle)."""

PRESET_READ_TIMEOUT_S = 15.0
"""Reading and checking a preset (the course's checks build loop models: seconds on a busy Pi)."""

PRESET_LIST_TIMEOUT_S = 30.0
"""Reading every preset of the folder for `presets` (and every demo for `demos`)."""

DEMO_READ_TIMEOUT_S = 60.0
"""Reading a demo and checking every step's preset as a start would (loop models: seconds each)."""

ANALYZE_TIMEOUT_S = 30.0
"""The Tune preview's two loop analyses (runtime.design.preview): about a second on a laptop."""


VIEWER_PROBE_TIMEOUT_S = 3.0
"""How long a viewer may take to answer the HTTP/2 handshake before it is refused."""

VIEWER_CONNECT_TIMEOUT_S = 15.0
"""The whole connect or disconnect, probe included (rerun sends the recording's properties)."""

LOOP_CALL_WORKERS = 4
"""Threads for commands relayed to the loop; each is bounded by a Runtime timeout. More
would not answer faster (they share the GIL) but would keep the event loop waiting longer."""

STATUS_MAX_AGE_S = 0.02
"""A status is built at most this often and shared by every client asking meanwhile (the
console polls at 10 Hz): building one takes milliseconds, and 200 polling clients must
not keep the server's threads, and with them the E-stop's request, waiting."""

OUTSIDE_WORKERS = 4
"""At most this many reads of files or viewer connections at once; a hung one keeps its slot."""

_Args = TypeVar("_Args", bound=Message)

_LOOP_CALLS = frozenset({"status", "stop", "abort", "reset", "set", "inject", "clear_faults"})


class OutsideWork:
    """Blocking work that may hang (files, network) in daemon threads, awaited with a timeout.

    A thread that never returns keeps one of `limit` slots and nothing else: the request
    is answered with a refusal when its time is up, other requests go on, and the process
    can still exit (daemon threads are not joined).
    """

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self._slots = asyncio.Semaphore(limit)

    async def run(self, what: str, timeout_s: float, fn: Callable[[], Any]) -> Any:
        """`fn()` in a daemon thread; its result, or its exception re-raised.

        Raises:
            CommandRefused: it did not finish within `timeout_s` (the message names `what`).
        """
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        try:
            await asyncio.wait_for(self._slots.acquire(), timeout_s)
        except TimeoutError:
            raise CommandRefused(f"{what} refused: {self.limit} earlier requests of the kind (files, "
                                 f"viewers) are still stuck after {timeout_s:g} s; see the runtime's log") from None
        done: asyncio.Future[Any] = loop.create_future()
        threading.Thread(target=self._work, args=(loop, fn, done), name="serve-outside", daemon=True).start()
        try:
            return await asyncio.wait_for(asyncio.shield(done), max(0.0, deadline - loop.time()))
        except TimeoutError:
            raise CommandRefused(f"{what} did not finish within {timeout_s:g} s (a file that never "
                                 "delivers, or a host that never answers); nothing was changed") from None

    def _work(self, loop: asyncio.AbstractEventLoop, fn: Callable[[], Any], done: asyncio.Future[Any]) -> None:
        try:
            outcome: tuple[bool, Any] = (True, fn())
        except BaseException as exc:  # noqa: BLE001 - handed to the awaiting request as it is
            outcome = (False, exc)
        try:
            loop.call_soon_threadsafe(self._finish, done, outcome)
        except RuntimeError:  # the event loop is closed: the server has stopped
            pass

    def _finish(self, done: asyncio.Future[Any], outcome: tuple[bool, Any]) -> None:
        self._slots.release()
        if done.done():  # its request timed out meanwhile
            return
        ok, value = outcome
        if ok:
            done.set_result(value)
        else:
            done.set_exception(value)


class SharedStatus:
    """The runtime's status, built at most once per `max_age_s` whoever asks for it."""

    def __init__(self, build: Callable[[], dict[str, Any]], max_age_s: float) -> None:
        self._build, self.max_age_s = build, max_age_s
        self._lock = threading.Lock()  # one build at a time; the others take its result
        self._status: dict[str, Any] | None = None
        self._built_s = 0.0

    def get(self) -> dict[str, Any]:
        with self._lock:
            if self._status is None or time.monotonic() - self._built_s > self.max_age_s:
                self._status, self._built_s = self._build(), time.monotonic()
            return self._status

    def forget(self) -> None:
        self._status = None


class CommandHandler:
    """Turns socket requests into Runtime calls, each on its path (module docstring)."""

    def __init__(self, runtime: Runtime, rig_path: Path, demos: DemoHost | None = None) -> None:
        self.runtime = runtime
        self.rig_path = rig_path
        self.demos = demos or DemoHost(runtime, rig_path)
        self.shutdown = asyncio.Event()
        self.consoles: set[str] = set()  # clients that heartbeat (by their name)
        self.last_estop: dict[str, Any] | None = None  # the latest E-stop's account, for status
        # raised (not real-time: a start may take a second): they hold the interpreter lock the
        # event loop needs, and must not sit preempted by normal-priority load while holding it
        raised = functools.partial(nice_thread, HEARTBEAT_NICE)
        self._loop_calls = ThreadPoolExecutor(LOOP_CALL_WORKERS, thread_name_prefix="serve-loop-call",
                                              initializer=raised)
        self._estop_sender = ThreadPoolExecutor(1, thread_name_prefix="serve-estop", initializer=raised)
        self._outside = OutsideWork(OUTSIDE_WORKERS)
        self._status_cache = SharedStatus(runtime.status, STATUS_MAX_AGE_S)

    def close(self) -> None:
        """Let the pools go; nothing waits for a command still running."""
        self._loop_calls.shutdown(wait=False, cancel_futures=True)
        self._estop_sender.shutdown(wait=False, cancel_futures=True)

    async def __call__(self, request: Request) -> dict[str, Any]:
        # the arguments as their model (runtime/ipc/messages.py): declared there once, not again here
        cmd = request.cmd
        params = request.params or parse_args(cmd, request.args)
        if cmd == "estop":
            return await self.estop(_as(params, EstopArgs).reason or "operator")
        if cmd == "heartbeat":
            return self._heartbeat(_as(params, HeartbeatArgs).client)
        if cmd == "shutdown":
            self._refuse_shutdown_while_moving()
            self.shutdown.set()
            return {}
        if cmd == "start":
            try:
                return await self._start(_as(params, StartArgs))
            finally:
                self._status_cache.forget()
        if cmd == "connect_viewer":
            return await self._connect_viewer(_as(params, ViewerArgs).url)
        if cmd == "disconnect_viewer":
            return await self._disconnect_viewer()
        if cmd == "presets":
            return await self._outside.run("presets", PRESET_LIST_TIMEOUT_S, _preset_list)
        if cmd == "demos":
            return await self._outside.run("demos", PRESET_LIST_TIMEOUT_S, self.demos.list)
        if cmd == "demo":  # a start reads the demo and every step's preset: outside, bounded
            demo = _as(params, DemoArgs)
            run = functools.partial(self.demos.command, demo.action, demo.name, demo.save_dir, demo.rounds)
            if demo.action == "start":
                return await self._outside.run(f"demo start {demo.name}", DEMO_READ_TIMEOUT_S, run)
            return await self._in_loop_pool(run)
        if cmd == "status":
            return await self._in_loop_pool(self._status)
        if cmd == "analyze":  # the Tune preview: CPU-bound, in a daemon thread, past nothing the loop needs
            return await self._outside.run("analyze", ANALYZE_TIMEOUT_S, functools.partial(self._analyze, params))
        if cmd in _LOOP_CALLS:
            try:
                return await self._in_loop_pool(getattr(self, f"_{cmd}"), params)
            finally:
                self._status_cache.forget()  # the next status shows what this command did
        raise CommandRefused(f"command {cmd!r} is not served by this runtime")

    async def _in_loop_pool(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        return await asyncio.get_running_loop().run_in_executor(
            self._loop_calls, functools.partial(fn, *args, **kwargs))

    # -- the E-stop and the heartbeat: never behind anything ------------------------------

    async def estop(self, reason: str) -> dict[str, Any]:
        """Latch the E-stop in the loop; the reply says when, in the runtime's clock
        (`time.monotonic`, which the loop process shares): `received_s` here, `latched_s`
        in the loop.

        Raises:
            MotionbenchError: the loop is gone or did not answer within ESTOP_REPLY_TIMEOUT_S.
        """
        received_s = time.monotonic()
        # sent from here when the pipe is free (no thread hop, no wait for the GIL); only
        # while another message is going down the pipe does the E-stop thread wait its turn
        reply = self.runtime.send_estop(reason, block=False)
        if reply is None:
            reply = await asyncio.get_running_loop().run_in_executor(
                self._estop_sender, self.runtime.send_estop, reason)
        try:
            ok, result = await asyncio.wait_for(asyncio.shield(asyncio.wrap_future(reply)), ESTOP_REPLY_TIMEOUT_S)
        except TimeoutError:
            raise MotionbenchError(f"the loop process did not answer the E-stop within "
                                   f"{ESTOP_REPLY_TIMEOUT_S:g} s; use the hardware E-stop") from None
        self._status_cache.forget()
        if not ok:
            raise CommandRefused(result)
        self.last_estop = {"reason": reason, "received_s": received_s, **result}
        return self.last_estop

    def _heartbeat(self, client: str = "") -> dict[str, Any]:
        self.consoles.add(client)
        self.runtime.heartbeat()
        return {"state": STATE_NAMES.get(int(self.runtime.control["state"]), "unknown")}

    # -- commands relayed to the loop ---------------------------------------------------

    def _status(self) -> dict[str, Any]:
        status = {**self._status_cache.get(), "last_estop": self.last_estop}
        demo = self.demos.status()
        if demo is not None:
            status["demo"] = demo
        return checked_status(finite_for_the_wire(status))

    # each takes its command's arguments model (runtime/ipc/messages.py: ARGS)

    def _stop(self, _: Any) -> dict[str, Any]:
        return self.runtime.call("stop")

    def _abort(self, _: Any) -> dict[str, Any]:
        return self.runtime.call("abort")

    def _reset(self, _: Any) -> dict[str, Any]:
        return self.runtime.call("reset")

    def _set(self, params: SetArgs) -> dict[str, Any]:
        return self.runtime.call("set", params.path, params.value)

    def _inject(self, params: InjectArgs) -> dict[str, Any]:
        return self.runtime.inject(params.kind, params.axis, params.value, params.at_s, params.duration_s)

    def _clear_faults(self, _: Any) -> dict[str, Any]:
        return self.runtime.clear_faults()

    def _analyze(self, params: AnalyzeArgs) -> dict[str, Any]:
        """What the model predicts for the running loop with `path` = `value`, beside now."""
        run = self.runtime.run
        if run is None or run.ended.is_set():
            raise CommandRefused("analyze refused: no experiment is running")
        tunable = run.live.as_status()["tunable"] if run.live is not None else {}
        current = {p: spec["value"] for p, spec in tunable.items()}
        return self.runtime.worker.preview(run.experiment, current, params.path, params.value,
                                           ANALYZE_TIMEOUT_S - 1.0)  # its refusal, not the thread's

    def _refuse_shutdown_while_moving(self) -> None:
        """The shutdown command (`motionbench shutdown`) ends an idle runtime only; SIGTERM
        still ends any (the run is safe-stopped as the runtime closes)."""
        run = self.runtime.run
        if run is not None and not run.ended.is_set():
            raise CommandRefused("shutdown refused: a run is in progress; stop it first (motionbench stop)")
        demo = self.demos.status()
        if demo is not None and demo.get("state") == "running":
            raise CommandRefused("shutdown refused: a demo is playing; stop it first (motionbench stop)")

    def client_left(self, client_id: str) -> None:
        """A connection closed (CommandServer.on_disconnect): when it was the last console,
        the runtime stops watching heartbeats once nothing moves (Runtime.console_left)."""
        if client_id in self.consoles:
            self.consoles.discard(client_id)
            if not self.consoles:
                self.runtime.console_left()

    # -- start: the preset read outside, the start in the loop pool -----------------------

    async def _start(self, params: StartArgs) -> dict[str, Any]:
        preset, rig, save = params.preset, params.rig, params.save
        if rig is not None and Path(rig).stem != self.runtime.rig.name and rig != self.runtime.rig.name:
            raise CommandRefused(f"this runtime drives rig {self.runtime.rig.name}, not {rig}")
        overrides = tuple(f"{k}={v}" for k, v in params.set.items())
        save_path = Path(save) if save else None
        if save_path is not None:
            _refuse_special_file(save_path, "save")
        _refuse_special_file(resolve_path(preset, presets_dir()), "preset")  # before it may take a worker
        experiment = await self._outside.run(
            f"start {preset}: reading the preset", PRESET_READ_TIMEOUT_S,
            functools.partial(self._read_preset, preset, overrides))
        try:
            run = await self._in_loop_pool(self.runtime.start_run, experiment, save_path)
        except TelemetryError as exc:  # the recording could not be created: nothing started
            raise CommandRefused(str(exc)) from None
        if experiment.preset.tunable:  # the Tune preview's loop as it starts, analysed before anyone asks
            self.runtime.worker.warm_up(run.experiment)
        if experiment.preset.kind == "identify":  # estimated here, in the server, once the run has ended
            from runtime.ident.report import identify_when_ended

            identify_when_ended(run)
        # the save path actually used: an existing file is never overwritten (run.notes says so)
        return {"preset": run.experiment.preset.name, "save": str(run.save_path) if run.save_path else None,
                "notes": run.notes}

    def _read_preset(self, preset: str, overrides: tuple[str, ...]) -> Any:
        try:
            return load_preset(preset, self.rig_path, overrides)
        except ConfigError as exc:
            raise CommandRefused("\n".join(exc.problems)) from None

    # -- the viewer: probed with a deadline before rerun is told to connect ---------------

    async def _connect_viewer(self, url: str | None = None) -> dict[str, Any]:
        forwarder = self.runtime.forwarder
        if forwarder is None:
            raise CommandRefused("no run is being recorded; start one first")
        target = url or DEFAULT_VIEWER_URL

        def connect() -> None:
            try:
                check_viewer(target, VIEWER_PROBE_TIMEOUT_S)
            except TelemetryError as exc:
                raise CommandRefused(str(exc)) from None
            forwarder.connect(target)

        await self._outside.run(f"connect_viewer {target}", VIEWER_CONNECT_TIMEOUT_S, connect)
        return {"url": url}

    async def _disconnect_viewer(self) -> dict[str, Any]:
        forwarder = self.runtime.forwarder
        if forwarder is None:
            raise CommandRefused("no run is being recorded")
        await self._outside.run("disconnect_viewer", VIEWER_CONNECT_TIMEOUT_S, forwarder.disconnect_viewer)
        return {}


def _as(params: Message, model: type[_Args]) -> _Args:
    """`params` as the model its command declares (the dispatch above picked it by name)."""
    if not isinstance(params, model):
        raise CommandRefused(f"internal error: arguments {type(params).__name__}, expected {model.__name__}")
    return params


def _preset_list() -> dict[str, Any]:
    return {"presets": [{"path": str(p), "name": n, "description": d} for p, n, d in list_presets()]}


def _refuse_special_file(path: Path, field: str) -> None:
    """A FIFO, socket or device as a preset or a recording would block the thread that
    opens it until someone else opens the other end: refuse it without opening it. A
    recording is never written through a symbolic link (one planted by another user
    would make the runtime overwrite whatever it points at)."""
    try:
        mode = (os.lstat if field == "save" else os.stat)(path).st_mode
    except OSError:
        return  # missing or unreadable: the reader says so in its own words
    if stat.S_ISREG(mode):
        return
    kind = ("a FIFO" if stat.S_ISFIFO(mode) else "a symbolic link" if stat.S_ISLNK(mode)
            else "a directory" if stat.S_ISDIR(mode) else "not a regular file")
    raise CommandRefused(f"{field} {path}: is {kind}; a {field} must be a regular file")


async def serve(rig: str, socket_path: Path | None = None) -> None:
    """Run the runtime server until SIGINT, SIGTERM or a shutdown command."""
    rig_obj, rig_path, _ = load_rig(rig)
    nice_thread(HEARTBEAT_NICE)  # inherited by the runtime's own threads (the loop's pipe reader)
    runtime = Runtime(rig_obj)
    runtime.start()
    handler = CommandHandler(runtime, rig_path)
    scheduling = raise_heartbeat_thread() or "normal"  # the event loop answers heartbeats; what it starts is not raised
    path = socket_path or default_socket_path()
    server = CommandServer(path, handler, on_disconnect=handler.client_left)
    try:
        await server.start()
        print(f"motionbench runtime: rig {rig_obj.name}, socket {path}, "
              f"real-time: {runtime.realtime_report.get('mode')}, event loop: {scheduling}", flush=True)
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, handler.shutdown.set)
        # the E-stop as a signal to the runtime (DESIGN 7): `kill -USR1 <pid>` safe-stops and latches
        loop.add_signal_handler(signal.SIGUSR1, lambda: asyncio.ensure_future(_signal_estop(handler)))
        await handler.shutdown.wait()
    finally:
        await server.stop()
        handler.close()
        runtime.close()


async def _signal_estop(handler: CommandHandler) -> None:
    try:
        await handler.estop("SIGUSR1 to the runtime")
    except MotionbenchError as exc:  # e.g. the loop is gone: nothing left to stop
        print(f"motionbench runtime: E-stop signal: {exc}", flush=True)
