"""`motionbench demo NAME --headless`: a playlist with no console, on its own runtime.

Only a demo that says `unattended: true`, on a rig that allows it, plays without an
operator. While it plays at wall-clock pace the runtime serves its socket, so a second
session's `motionbench estop` (or `kill -USR1`) ends it; Ctrl-C safe-stops the current
run and ends the playlist (twice: torque off).
"""

from __future__ import annotations

import asyncio
import signal
import sys
from pathlib import Path
from typing import TextIO

from runtime.demo.host import DemoHost
from runtime.demo.schema import LoadedDemo, load_demo
from runtime.errors import ConfigError, IpcError, MotionbenchError
from runtime.loop_host import Runtime

EXIT_OK, EXIT_TRIPPED, EXIT_INTERRUPTED = 0, 2, 130


def unattended_problems(loaded: LoadedDemo) -> list[str]:
    """Why this demo may not play with no operator at a console (empty: it may)."""
    problems = []
    name = loaded.demo.name
    if not loaded.demo.unattended:
        problems.append(f"{loaded.path}: unattended: a headless demo plays with no operator at a console; "
                        f"set `unattended: true` in the demo (its rig must allow it), or play it from the "
                        f"console: `motionbench demo {name}`")
    if not loaded.rig.allow_unattended:
        problems.append(f"{loaded.rig_path}: allow_unattended: rig {loaded.rig.name} does not allow unattended "
                        f"demos; play it from the console, where the operator's presence is watched")
    return problems


def run_demo_headless(name: str, *, rig: str | None = None, save_dir: Path | None = None, rounds: int | None = None,
                      as_fast_as_possible: bool = False, socket_path: Path | None = None,
                      out: TextIO | None = None) -> int:
    """Play a demo to its end; returns the exit code (0 finished, 2 tripped or refused,
    130 interrupted).

    Raises:
        ConfigError: the demo, a step or the unattended rule refuse it (nothing started).
        MotionbenchError: the runtime did not come up, or its socket is taken.
    """
    out = out or sys.stderr  # looked up now, so a redirected stderr is the one written to
    loaded = load_demo(name, rig, rounds)
    problems = unattended_problems(loaded)
    if problems:
        raise ConfigError(problems)
    if save_dir is not None:
        save_dir.mkdir(parents=True, exist_ok=True, mode=0o700)
    runtime = Runtime(loaded.rig, as_fast_as_possible=as_fast_as_possible)
    try:
        runtime.start()
        print(f"motionbench demo {loaded.demo.name}: {len(loaded.demo.steps)} steps on {loaded.rig.name}, "
              f"repeat {loaded.demo.repeat}", file=out)
        host = DemoHost(runtime, loaded.rig_path, as_fast_as_possible=as_fast_as_possible, echo=out)
        serve = not as_fast_as_possible or socket_path is not None
        return asyncio.run(_play(runtime, host, loaded, save_dir, socket_path if serve else None, serve, out))
    finally:
        runtime.close()


async def _play(runtime: Runtime, host: DemoHost, loaded: LoadedDemo, save_dir: Path | None,
                socket_path: Path | None, serve: bool, out: TextIO) -> int:
    from runtime.ipc.protocol import default_socket_path
    from runtime.ipc.socket_server import CommandServer
    from runtime.daemon import CommandHandler, _signal_estop

    server = None
    handler = CommandHandler(runtime, loaded.rig_path, demos=host)  # the E-stop's path, served or not
    if serve:
        path = socket_path or default_socket_path()
        server = CommandServer(path, handler)
        try:
            await server.start()
        except IpcError as exc:
            raise MotionbenchError(f"{exc}; a console's runtime plays demos too (`motionbench demo "
                                   f"{loaded.demo.name}`), or give this one its own --socket") from None
        print(f"  socket {path}: `motionbench estop` from another session ends the demo", file=out)
    interrupts = 0
    loop = asyncio.get_running_loop()

    def interrupt() -> None:
        nonlocal interrupts
        interrupts += 1
        runner = host.runner
        if interrupts == 1 and runner is not None:
            print("\ninterrupted: safe stop, the playlist ends (Ctrl-C again to cut torque)", file=out)
            runner.stop("interrupted (Ctrl-C)")
        else:
            asyncio.ensure_future(asyncio.to_thread(_quiet, runtime, "abort"))

    loop.add_signal_handler(signal.SIGINT, interrupt)
    loop.add_signal_handler(signal.SIGUSR1, lambda: asyncio.ensure_future(_signal_estop(handler)))
    try:
        host.start(loaded, save_dir)
        while host.active:
            await asyncio.sleep(0.1)
    finally:
        loop.remove_signal_handler(signal.SIGINT)
        loop.remove_signal_handler(signal.SIGUSR1)
        if server is not None:
            await server.stop()
        handler.close()
    state = host.runner.state
    if interrupts:
        return EXIT_INTERRUPTED
    return EXIT_TRIPPED if state.state in ("tripped", "refused") else EXIT_OK


def _quiet(runtime: Runtime, command: str) -> None:
    try:
        runtime.call(command)
    except MotionbenchError:
        pass
