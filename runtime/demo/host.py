"""A demo inside a served runtime: started, paused, skipped and stopped over the socket.

The playlist runs in its own thread of the server process, so that it goes on while a
console comes and goes (its silence is judged by the rig's on_console_loss policy, as for
any run) and so that a second session's `motionbench estop` ends it.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any, TextIO

from runtime.demo.runner import DemoRunner, SimulatedClock, WallClock
from runtime.demo.schema import LoadedDemo, list_demos, load_demo
from runtime.errors import CommandRefused, ConfigError

ACTIONS = ("start", "pause", "resume", "skip", "stop")


class DemoHost:
    """At most one demo at a time on one Runtime."""

    def __init__(self, runtime: Any, rig_path: Path, *, as_fast_as_possible: bool = False,
                 echo: TextIO | None = None) -> None:
        self.runtime = runtime
        self.echo = echo  # headless: the progress lines go to the terminal too
        self.rig_path = rig_path
        self.as_fast_as_possible = as_fast_as_possible
        self.runner: DemoRunner | None = None
        self._thread: threading.Thread | None = None
        self.lines: list[str] = []  # the runner's progress, newest last (status shows the tail)

    def command(self, action: str, name: str | None = None, save_dir: str | None = None,
                rounds: float | None = None) -> dict[str, Any]:
        """One operator action.

        Raises:
            CommandRefused: an unknown action, a bad demo file, a second demo, nothing to act on.
        """
        if action not in ACTIONS:
            raise CommandRefused(f"demo: unknown action {action!r}; allowed: {', '.join(ACTIONS)}")
        if action == "start":
            return self.start(self._load(name, rounds), Path(save_dir) if save_dir else None)
        runner = self.runner
        if runner is None or not self.active:
            raise CommandRefused(f"demo {action}: no demo is playing")
        getattr(runner, action)()
        return {"demo": runner.loaded.demo.name, "action": action}

    def start(self, loaded: LoadedDemo, save_dir: Path | None) -> dict[str, Any]:
        if self.active:
            raise CommandRefused(f"demo {self.runner.loaded.demo.name} is playing; stop it first")
        if loaded.rig.name != self.runtime.rig.name:
            raise CommandRefused(f"demo {loaded.demo.name} runs on rig {loaded.rig.name}; "
                                 f"this runtime drives {self.runtime.rig.name}")
        clock = SimulatedClock() if self.as_fast_as_possible else WallClock()
        runner = DemoRunner(self.runtime, loaded, save_dir, clock)
        self.lines = []
        runner.on_progress = self._note
        self.runner = runner
        self._thread = threading.Thread(target=runner.run, name=f"demo-{loaded.demo.name}", daemon=True)
        self._thread.start()
        return {"demo": loaded.demo.name, "steps": len(loaded.demo.steps)}

    @property
    def active(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def wait(self, timeout_s: float | None = None) -> None:
        if self._thread is not None:
            self._thread.join(timeout_s)

    def status(self) -> dict[str, Any] | None:
        if self.runner is None:
            return None
        return {**self.runner.status(), "active": self.active, "log": self.lines[-8:]}

    def list(self) -> dict[str, Any]:
        return {"demos": [{"path": str(p), "name": n, "description": d} for p, n, d in list_demos()]}

    def _load(self, name: str | None, rounds: float | None) -> LoadedDemo:
        if not name:
            raise CommandRefused("demo start: name the demo (see `motionbench demo --list`)")
        if rounds is not None and (rounds != int(rounds) or rounds < 1):
            raise CommandRefused(f"demo start: rounds must be a whole number, 1 or more (got {rounds:g})")
        try:
            return load_demo(name, self.rig_path, None if rounds is None else int(rounds))
        except ConfigError as exc:
            raise CommandRefused("\n".join(exc.problems)) from None

    def _note(self, line: str) -> None:
        self.lines.append(line)
        del self.lines[:-50]
        if self.echo is not None:
            print(line, file=self.echo, flush=True)
