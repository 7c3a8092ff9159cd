"""`motionbench demo`: options (declared here, added to runtime/cli.py) and dispatch."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from runtime.errors import ConfigError


def add_parser(sub: argparse._SubParsersAction) -> None:
    demo = sub.add_parser("demo", help="play a demo: a playlist of presets (presets/demos/)")
    demo.add_argument("name", nargs="?", help="demo file or name under presets/demos/")
    demo.add_argument("--list", action="store_true", help="list the demos")
    demo.add_argument("--headless", action="store_true",
                      help="play without a console (the demo must say unattended: true, the rig allow it)")
    demo.add_argument("--rig", help="rig file or name for every step")
    demo.add_argument("--save-dir", type=Path, metavar="DIR", help="record each run to DIR/<demo>-r001-s01-<preset>.rrd")
    demo.add_argument("--rounds", type=int, metavar="N", help="play the playlist N times (instead of its repeat)")
    demo.add_argument("--as-fast-as-possible", action="store_true",
                      help="headless on a simulated rig: no deadlines, rests accounted but not waited")
    demo.add_argument("--socket", type=Path, help="headless: serve this socket (default: $MOTIONBENCH_SOCKET or per user)")


def wants_console(args: argparse.Namespace) -> bool:
    """`motionbench demo NAME` without --headless (or --list) plays it in the console."""
    return bool(args.name) and not args.list and not args.headless


def run(args: argparse.Namespace) -> int:
    """--list, or a headless demo (the console's path is `console_args`)."""
    from runtime.demo.schema import list_demos

    if args.list or not args.name:
        found = list_demos()
        if not found:
            print("no demos in presets/demos/", file=sys.stderr)
            return 1
        width = max(len(name) for _, name, _ in found)
        for _path, name, description in found:
            print(f"{name:<{width}}  {description}")
        return 0 if args.list else 2
    if args.rounds is not None and args.rounds < 1:
        print(f"motionbench demo: --rounds must be 1 or more (got {args.rounds})", file=sys.stderr)
        return 2
    from runtime.demo.headless import run_demo_headless

    return run_demo_headless(args.name, rig=args.rig, save_dir=args.save_dir, rounds=args.rounds,
                             as_fast_as_possible=args.as_fast_as_possible, socket_path=args.socket)


def console_args(args: argparse.Namespace) -> argparse.Namespace:
    """The console's options for a demo played there: a runtime on the demo's rig, the demo
    started once attached. The demo is read (and refused) here, before a console opens.

    Raises:
        ConfigError: the demo or one of its steps is not valid.
    """
    from runtime.demo.schema import load_demo

    if args.as_fast_as_possible:
        raise ConfigError(["--as-fast-as-possible: a demo in the console runs at wall-clock pace (add --headless)"])
    loaded = load_demo(args.name, args.rig, rounds=args.rounds)
    return argparse.Namespace(rig=args.rig or str(loaded.rig_path), rig_asked=None, attach=None, save_dir=args.save_dir,
                              no_save=False, overrides=[], demo=str(loaded.path), demo_rounds=args.rounds)
