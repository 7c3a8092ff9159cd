"""Shell verbs for a second session or a script: status, stop, estop, reset, shutdown.

Each talks to the runtime's socket like the console does, with the same refusals, and
exits 0 when the runtime did it, 2 when it refused (the reason is printed), 1 when no
runtime answers.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, TextIO

from runtime.errors import CommandRefused, IpcError

VERBS = {
    "status": "print the runtime's state (and a demo's), --json for all of it",
    "stop": "safe stop of the run in progress (a demo's playlist ends too)",
    "estop": "E-stop: safe stop, latched, from any session",
    "reset": "reset a trip (refused while its cause is present or the bench moves)",
    "shutdown": "end the runtime, e.g. to start one on another rig (refused during a run or a demo)",
}
EXIT_OK, EXIT_NO_RUNTIME, EXIT_REFUSED = 0, 1, 2


def add_parsers(sub: argparse._SubParsersAction) -> None:
    for verb, text in VERBS.items():
        parser = sub.add_parser(verb, help=text)
        parser.add_argument("--socket", type=Path, help="the runtime's socket (default: $MOTIONBENCH_SOCKET or per user)")
        if verb == "status":
            parser.add_argument("--json", action="store_true", help="the whole status reply as JSON")


def run(args: argparse.Namespace, out: TextIO | None = None, err: TextIO | None = None) -> int:
    from runtime.ipc.client import RuntimeClient

    out, err = out or sys.stdout, err or sys.stderr  # looked up now: a redirected stream is the one used
    client = RuntimeClient(args.socket, timeout_s=5.0)
    try:
        with client:
            if args.command == "status":
                status = client.call("status")
                print(json.dumps(status, indent=2) if args.json else format_status(status), file=out)
                return EXIT_OK
            if args.command == "estop":
                client.call("estop", reason="`motionbench estop` from a shell")
                _end_demo(client)
                print("E-STOP sent: the runtime brakes to a safe stop, then torque off (latched)", file=out)
            elif args.command == "stop":
                _end_demo(client)
                client.call("stop")
                print("stop: braking to standstill", file=out)
            elif args.command == "shutdown":
                client.call("shutdown")
                print("shutdown: the runtime ends; the next `motionbench console` starts a new one", file=out)
            else:
                client.call("reset")
                print("reset: latch cleared, bench idle", file=out)
            return EXIT_OK
    except CommandRefused as exc:
        print(f"motionbench {args.command}: refused: {exc}", file=err)
        return EXIT_REFUSED
    except IpcError as exc:
        print(f"motionbench {args.command}: {exc}", file=err)
        return EXIT_NO_RUNTIME


def _end_demo(client: Any) -> None:
    """A stop or an E-stop from a shell ends a playing demo as well (no next step starts)."""
    try:
        client.call("demo", action="stop")
    except CommandRefused:  # no demo playing (or an older runtime without demos)
        pass


def format_status(status: dict[str, Any]) -> str:
    """A few lines: state, run, first trip, demo (the status read through runtime.ipc.status)."""
    from runtime.ipc.status import read_status

    reply = read_status(status)
    lines = [f"state {reply.state if 'state' in reply.model_fields_set else '?'} on rig {reply.rig or '?'}"
             + ("" if reply.loop_alive or "loop_alive" not in reply.model_fields_set else "  (loop process DOWN)")]
    run = reply.run
    if run is not None:
        lines.append(f"run {run.preset}: {'ended' if run.ended else 'in progress'}, "
                     f"t = {float(reply.live.get('run_time_s', 0.0)):.2f} s"
                     + (f", recording {run.save}" if run.save else ""))
        for trip in run.trips:  # in words where the runtime gave them (Trip.describe)
            lines.append(f"  trip {trip.text or f'{trip.interlock} at t={float(trip.time_s or 0.0):.3f} s'}")
    if reply.state == "tripped":
        lines.append("  latched: torque stays off until `motionbench reset` (refused while the cause is present "
                     "or the bench moves)")
    demo = reply.demo
    if demo:
        current = demo.get("current") or {}
        nxt = demo.get("next") or {}
        lines.append(f"demo {demo.get('name')}: {demo.get('state')}, step {current.get('step', -1) + 1} "
                     f"{current.get('preset', '-')}, next {nxt.get('preset', '-')}"
                     + (f" ({demo['reason']})" if demo.get("reason") else ""))
    return "\n".join(lines)
