"""Operator presence under load (issue 10, point 2), printed as a table; never asserted.

Consecutive console-started runs, each in a real pty whose fake terminal answers the
console's round trips (tests/console/pty_terminal.py), attached to a runtime on the
default rig (heartbeat_timeout_s 0.5): none may trip. Then one run whose terminal
stops reading: it must trip within heartbeat_timeout_s + 0.5 s of run time.

Run it under the load the suite is checked with (`--load` starts benchmarks/load.py once
the runtime and the console are up, and stops it at the end; a runtime started under
that load may take longer than its 30 s to bring its loop up on a 2-core machine):

    python benchmarks/bench_presence.py --runs 10 --seconds 30 --load
    python benchmarks/bench_presence.py --runs 10 --seconds 30 --load --spinners $(nproc)

The second keeps every core busy with normal-priority spinners besides the stalls.
docs/safety.md ("Operator presence") has the figures.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' helpers, run from anywhere

from runtime.config.load import presets_dir  # noqa: E402
from tests.console.conftest import RuntimeProcess  # noqa: E402
from tests.console.pty_terminal import FakeTerminal  # noqa: E402
from tests.console.terminal import client_env, console_command, make_test_presets  # noqa: E402

RIG = presets_dir() / "rigs" / "sim-paper.yaml"
TIMEOUT_S = 0.5
HOME, DOWN = "\x1b[H", "\x1b[B"


def console(runtime: RuntimeProcess, folder: Path, seconds: float) -> FakeTerminal:
    env = client_env() | {"MOTIONBENCH_PRESETS": str(make_test_presets(folder))}
    command = [*console_command(), "console", "--attach", str(runtime.socket), "--no-save",
               "--set", f"duration_s={seconds:g}"]
    terminal = FakeTerminal(command, env, folder)
    runtime.wait_status(lambda s: s["live"]["heartbeat_required"] == 1.0, timeout_s=60)
    return terminal


def one_run(runtime: RuntimeProcess, terminal: FakeTerminal, seconds: float, freeze_at_s: float | None) -> dict:
    """Start velocity-pi from the console's keys; the run's end (and the freeze's run time)."""
    before = runtime.status().get("run")  # the last run's record, final once settled
    terminal.type("1" + HOME + DOWN + "s")
    runtime.wait_status(lambda s: s.get("run") not in (None, before), timeout_s=60)  # this run's record is up
    frozen_at_s = None
    if freeze_at_s is not None:
        runtime.wait_status(lambda s: s["live"]["run_time_s"] >= freeze_at_s or s.get("run", {}).get("ended"), timeout_s=60)
        terminal.stop_reading()
        frozen_at_s = runtime.status()["live"]["run_time_s"]
    status = runtime.wait_status(lambda s: s.get("run", {}).get("ended"), timeout_s=seconds + 60)
    trips = status["run"]["trips"]
    return {"tripped": bool(trips), "trip": trips[0] if trips else None, "frozen_at_s": frozen_at_s,
            "run_s": status["run"].get("duration_s", 0.0)}


def settle(runtime: RuntimeProcess) -> None:
    runtime.wait_status(lambda s: not s["live"]["torque_on"], timeout_s=30)
    if runtime.status()["state"] == "tripped":
        runtime.wait_status(lambda s: abs(s["live"]["motor_velocity_rad_s"]) < 0.5
                            and abs(s["live"]["load_velocity_rad_s"]) < 0.5, timeout_s=30)
        runtime.client.call("heartbeat", client="bench")
        runtime.client.call("reset")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--load", action="store_true", help="run under benchmarks/load.py")
    parser.add_argument("--spinners", type=int, default=1,
                        help="load.py's normal-priority spinners (with --load; one per core: --spinners $(nproc))")
    args = parser.parse_args()
    print(f"load average before: {' '.join(f'{x:.1f}' for x in os.getloadavg())}", flush=True)
    with tempfile.TemporaryDirectory() as folder:
        runtime = RuntimeProcess(Path(folder), rig=RIG)
        terminal = load = None
        try:
            terminal = console(runtime, Path(folder), args.seconds)
            if args.load:
                load = subprocess.Popen([sys.executable, str(Path(__file__).with_name("load.py")),
                                         "--spinners", str(args.spinners)])
            print(f"{'run':>4} {'length s':>9} {'tripped':>8}  trip   (floor: no trip)")
            spurious = other = 0
            for index in range(args.runs):
                result = one_run(runtime, terminal, args.seconds, None)
                interlock = result["trip"]["interlock"] if result["trip"] else None
                spurious += interlock == "console_heartbeat"
                other += interlock not in (None, "console_heartbeat")
                text = f"{interlock} {result['trip']['value']:.2f}" if result["trip"] else "-"
                print(f"{index + 1:>4} {result['run_s']:>9.2f} {str(result['tripped']):>8}  {text}", flush=True)
                settle(runtime)
            result = one_run(runtime, terminal, args.seconds, freeze_at_s=2.0)
            delay_s = result["trip"]["time_s"] - result["frozen_at_s"] if result["trip"] else float("nan")
            print(f"\nspurious console_heartbeat trips: {spurious} of {args.runs} runs (floor 0)")
            if other:  # the loop itself starved (e.g. other real-time work on its core): not presence
                print(f"runs ended by other interlocks: {other} of {args.runs}")
            print(f"terminal stops reading: trip {result['trip'] and result['trip']['interlock']} "
                  f"{delay_s:.2f} s of run time after the freeze (floor <= {TIMEOUT_S + 0.5:.2f} s); "
                  f"load average after {' '.join(f'{x:.1f}' for x in os.getloadavg())}"
                  f"{f' with load.py --spinners {args.spinners}' if load else ''}")
        finally:
            if load is not None:
                load.terminate()
                load.wait(10)
            if terminal is not None:
                terminal.close()
            runtime.close()


if __name__ == "__main__":
    main()
