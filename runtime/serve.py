"""`motionbench serve`: the command socket in front of a long-lived Runtime.

Consoles attach and detach; the runtime and its loop process stay. Every command
gets a reply; refusals carry the reason. Blocking work runs in worker threads so
that heartbeats and status keep flowing.
"""

from __future__ import annotations

import asyncio
import signal
from pathlib import Path
from typing import Any

from runtime.config.load import list_presets, load_rig
from runtime.demo.host import DemoHost
from runtime.errors import CommandRefused, ConfigError, MotionbenchError
from runtime.ipc.protocol import Request, default_socket_path
from runtime.ipc.server import CommandServer
from runtime.presets import load_preset
from runtime.server import Runtime


class CommandHandler:
    """Turns socket requests into Runtime calls."""

    def __init__(self, runtime: Runtime, rig_path: Path, demos: DemoHost | None = None) -> None:
        self.runtime = runtime
        self.rig_path = rig_path
        self.demos = demos or DemoHost(runtime, rig_path)
        self.shutdown = asyncio.Event()

    async def __call__(self, request: Request) -> dict[str, Any]:
        method = getattr(self, f"_{request.cmd}", None)
        if method is None:
            raise CommandRefused(f"command {request.cmd!r} is not served by this runtime")
        return await asyncio.to_thread(method, **request.args)

    def _status(self) -> dict[str, Any]:
        status = self.runtime.status()
        demo = self.demos.status()
        if demo is not None:
            status["demo"] = demo
        return status

    def _heartbeat(self, client: str = "") -> dict[str, Any]:
        self.runtime.heartbeat()
        return {"state": self.runtime.status()["state"]}

    def _start(self, preset: str, rig: str | None = None, set: dict[str, Any] | None = None,
               save: str | None = None) -> dict[str, Any]:
        if rig is not None and Path(rig).stem != self.runtime.rig.name and rig != self.runtime.rig.name:
            raise CommandRefused(f"this runtime drives rig {self.runtime.rig.name}, not {rig}")
        overrides = tuple(f"{k}={v}" for k, v in (set or {}).items())
        try:
            experiment = load_preset(preset, self.rig_path, overrides)
        except ConfigError as exc:
            raise CommandRefused("\n".join(exc.problems)) from None
        run = self.runtime.start_run(experiment, Path(save) if save else None)
        if experiment.preset.kind == "identify":  # estimated here, in the server, once the run has ended
            from runtime.ident.report import identify_when_ended

            identify_when_ended(run)
        return {"preset": run.experiment.preset.name, "save": save}

    def _stop(self) -> dict[str, Any]:
        return self.runtime.call("stop")

    def _abort(self) -> dict[str, Any]:
        return self.runtime.call("abort")

    def _estop(self, reason: str = "operator") -> dict[str, Any]:
        return self.runtime.call("estop", reason)

    def _reset(self) -> dict[str, Any]:
        return self.runtime.call("reset")

    def _set(self, path: str, value: float) -> dict[str, Any]:
        return self.runtime.call("set", path, value)

    def _connect_viewer(self, url: str | None = None) -> dict[str, Any]:
        forwarder = self.runtime.forwarder
        if forwarder is None:
            raise CommandRefused("no run is being recorded; start one first")
        forwarder.connect(url)
        return {"url": url}

    def _disconnect_viewer(self) -> dict[str, Any]:
        forwarder = self.runtime.forwarder
        if forwarder is None:
            raise CommandRefused("no run is being recorded")
        forwarder.disconnect_viewer()
        return {}

    def _inject(self, kind: str, axis: str = "motor", value: float | None = None,
                at_s: float | None = None, duration_s: float | None = None) -> dict[str, Any]:
        return self.runtime.inject(kind, axis, value, at_s, duration_s)

    def _clear_faults(self) -> dict[str, Any]:
        return self.runtime.clear_faults()

    def _presets(self) -> dict[str, Any]:
        return {"presets": [{"path": str(p), "name": n, "description": d} for p, n, d in list_presets()]}

    def _demos(self) -> dict[str, Any]:
        return self.demos.list()

    def _demo(self, action: str, name: str | None = None, save_dir: str | None = None,
              rounds: float | None = None) -> dict[str, Any]:
        return self.demos.command(action, name, save_dir, rounds)

    def _shutdown(self) -> dict[str, Any]:
        self.shutdown.set()
        return {}


async def serve(rig: str, socket_path: Path | None = None) -> None:
    """Run the runtime server until SIGINT, SIGTERM or a shutdown command."""
    rig_obj, rig_path, _ = load_rig(rig)
    runtime = Runtime(rig_obj)
    runtime.start()
    handler = CommandHandler(runtime, rig_path)
    path = socket_path or default_socket_path()
    server = CommandServer(path, handler)
    try:
        await server.start()
        print(f"motionbench runtime: rig {rig_obj.name}, socket {path}, "
              f"real-time: {runtime.realtime_report.get('mode')}", flush=True)
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, handler.shutdown.set)
        # the E-stop as a signal to the runtime (DESIGN 7): `kill -USR1 <pid>` safe-stops and latches
        loop.add_signal_handler(signal.SIGUSR1, lambda: asyncio.ensure_future(_signal_estop(runtime)))
        await handler.shutdown.wait()
    finally:
        await server.stop()
        runtime.close()


async def _signal_estop(runtime: Runtime) -> None:
    try:
        await asyncio.to_thread(runtime.call, "estop", "SIGUSR1 to the runtime")
    except MotionbenchError as exc:  # e.g. the loop is gone: nothing left to stop
        print(f"motionbench runtime: E-stop signal: {exc}", flush=True)
