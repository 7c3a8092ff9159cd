"""`motionbench console`: attach to (or start) a runtime and run the console.

The options are declared in `runtime/cli.py` (argparse only); this module is the
one place the runtime's command line imports the console, lazily, to run it."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from console.link import ConsoleError, attach_or_spawn
from console.presence import raise_thread_priority
from console.terminal import LOCALE_HINT, launch_environ, prepare_colors, utf8_locale
from runtime.config.load import parse_assignment
from runtime.errors import ConfigError

if TYPE_CHECKING:  # the screens import textual, which must wait for prepare_colors
    from console.views.presets import PresetLoader

DEFAULT_SAVE_DIR = Path.home() / "motionbench-recordings"
DEFAULT_RIG = "sim-paper"  # of a runtime the console starts without --rig


def refuse_another_rig(socket_path: Path, asked: str) -> None:
    """`--rig` names the rig of a runtime the console starts; a runtime already answering
    drives its own. Attaching to it anyway put a student who asked for the EtherCAT rig on
    the simulator, said only in the state bar.

    Raises:
        ConsoleError: the runtime drives another rig (both named, and how to end it), or
            `asked` is no rig.
    """
    from runtime.config.load import load_rig
    from runtime.errors import MotionbenchError
    from runtime.ipc.client import RuntimeClient

    try:
        wanted = load_rig(asked)[0].name
    except ConfigError as exc:
        raise ConsoleError("--rig: " + "; ".join(exc.problems)) from None
    try:
        with RuntimeClient(socket_path, timeout_s=5.0) as client:
            driven = str(client.call("status").get("rig") or "")
    except MotionbenchError as exc:
        raise ConsoleError(f"the runtime at {socket_path} did not say its rig: {exc}") from None
    if driven and driven != wanted:
        raise ConsoleError(f"the runtime at {socket_path} drives rig {driven}, not {wanted} (--rig is the rig of "
                           f"a runtime the console starts); end it first with `motionbench shutdown` (refused "
                           f"during a run), or attach to it without --rig")


def run(args: argparse.Namespace, load_preset: PresetLoader) -> int:
    """Attach or spawn, then run the app until the operator quits; its preset browser
    checks each preset with `load_preset` (runtime.presets.load_preset)."""
    prepare_colors()  # before textual reads TEXTUAL_COLOR_SYSTEM at its import
    if not utf8_locale(launch_environ()):
        print(f"motionbench console: {LOCALE_HINT}", file=sys.stderr)
    from console.app import ConsoleApp  # textual only once the arguments are good

    try:
        overrides: dict[str, Any] = dict(parse_assignment(text) for text in args.overrides)
    except ConfigError as exc:
        print("motionbench console: " + "; ".join(exc.problems), file=sys.stderr)
        return 2
    try:
        attached = attach_or_spawn(args.attach, args.rig or DEFAULT_RIG, spawn=args.attach is None)
        asked = getattr(args, "rig_asked", args.rig)  # a demo's own rig is not the operator's --rig
        if attached.spawned_pid is None and asked is not None:
            refuse_another_rig(attached.socket_path, asked)
    except ConsoleError as exc:
        print(f"motionbench console: {exc}", file=sys.stderr)
        return 1
    if attached.spawned_pid is not None:
        print(f"started a runtime (pid {attached.spawned_pid}, log {attached.log_path})", file=sys.stderr)
    save_dir = None if args.no_save else (args.save_dir or DEFAULT_SAVE_DIR)
    if save_dir is not None:
        save_dir.mkdir(parents=True, exist_ok=True, mode=0o700)  # recordings are the operator's alone
    # the whole console, not only its presence threads: they share one interpreter lock, and
    # a UI thread left at a lower priority would hold it, and them, up on a busy machine.
    # After the spawn (a runtime it started keeps its own priority), before any thread starts.
    raise_thread_priority()
    ConsoleApp(attached.socket_path, save_dir=save_dir, start_overrides=overrides, load_preset=load_preset,
               demo=getattr(args, "demo", None), demo_rounds=getattr(args, "demo_rounds", None)).run()
    return 0
