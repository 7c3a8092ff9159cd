"""The `motionbench` command line: presets, check, run, serve, console; export, report, compare."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from runtime.errors import ConfigError, MotionbenchError


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="motionbench", description="Motion-control experiments on a two-mass servo bench.")
    sub = parser.add_subparsers(dest="command", required=True)
    presets = sub.add_parser("presets", help="list the presets with a line each")
    presets.add_argument("--copy", type=Path, metavar="DIR",
                         help="copy the shipped presets, rigs and models to DIR, to edit (then MOTIONBENCH_PRESETS=DIR)")
    check = sub.add_parser("check", help="validate a preset (and its rig)")
    check.add_argument("preset", help="preset file or name")
    check.add_argument("--rig", help="rig file or name instead of the preset's own")
    check.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", dest="overrides")
    run = sub.add_parser("run", help="run a preset")
    run.add_argument("preset", help="preset file or name")
    run.add_argument("--headless", action="store_true", help="run here, without a console (required for now)")
    run.add_argument("--rig", help="rig file or name instead of the preset's own")
    run.add_argument("--save", type=Path, metavar="FILE.rrd", help="write the recording to this file")
    run.add_argument("--summary", type=Path, metavar="FILE.json", help="write the run's summary as JSON")
    run.add_argument("--model", type=Path, metavar="FILE.yaml",
                     help="identification presets: write the fitted model here (default: next to --summary or --save)")
    run.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", dest="overrides",
                     help="override a preset value, e.g. controller.velocity.kp=0.05 (repeatable)")
    run.add_argument("--as-fast-as-possible", action="store_true",
                     help="simulator only: step the cycle without waiting for deadlines (deterministic)")
    run.add_argument("--connect", nargs="?", const="", default=None, metavar="URL",
                     help="stream to a running rerun viewer (default URL when none is given)")
    run.add_argument("--no-baseline", action="store_true",
                     help="run the preset alone, without its baseline and variants (the paired runs of its lesson)")
    run.add_argument("--inject", action="append", default=[], metavar="FAULT[:k=v,...]", dest="injections",
                     help="inject a fault for teaching, e.g. encoder_jump:axis=load,value=0.5,at_s=1 "
                          "(repeatable; see docs/safety.md)")
    analyze = sub.add_parser("analyze", help="the loop the model predicts: margins, Ms, modes, bandwidth, steps")
    analyze.add_argument("preset", help="preset file or name")
    analyze.add_argument("--rig", help="rig file or name instead of the preset's own")
    analyze.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", dest="overrides",
                         help="a proposed value, e.g. controller.velocity.kp=0.1 (repeatable)")
    analyze.add_argument("--model", metavar="FILE", help="a model file (two_mass section, e.g. an identified one)")
    analyze.add_argument("--png", type=Path, metavar="FILE.png", help="draw Bode, Nyquist and the predicted steps")
    analyze.add_argument("--json", action="store_true", help="print the numbers as JSON")
    virtual = sub.add_parser("virtual-drives", help="answer EtherCAT frames on IF as the rig's virtual drives")
    virtual.add_argument("--ifname", required=True, help="the drives' end of the veth pair")
    virtual.add_argument("--rig", required=True, help="rig file or name (backend ethercat)")
    virtual.add_argument("--product-code", type=lambda text: int(text, 0), default=None,
                         help="report this product code instead of the rig's (to test identity checks)")
    virtual.add_argument("--no-complete-access", action="store_true", help="announce no CoE complete access")
    virtual.add_argument("--create-veth", metavar="MASTER_IF",
                         help="create the veth pair MASTER_IF/IF first (removed again at exit)")
    serve = sub.add_parser("serve", help="run the runtime server for consoles")
    serve.add_argument("--rig", default="sim-paper", help="rig file or name (default: sim-paper)")
    serve.add_argument("--socket", type=Path, help="Unix socket path (default: $MOTIONBENCH_SOCKET or per user)")
    console = sub.add_parser("console", help="the operator console: attach to a runtime, or start one")
    console.add_argument("--rig", help="rig of a runtime the console starts (default: sim-paper); a runtime "
                                       "already running on another rig is refused, not attached")
    console.add_argument("--attach", type=Path, metavar="SOCKET",
                         help="attach to the runtime at this socket; never start one")
    console.add_argument("--save-dir", type=Path, metavar="DIR",
                         help="where each run's .rrd goes (default: ~/motionbench-recordings)")
    console.add_argument("--no-save", action="store_true", help="do not record runs to files")
    console.add_argument("--set", action="append", default=[], metavar="PATH=VALUE", dest="overrides",
                         help="override a preset value at every start, e.g. duration_s=30 (repeatable)")
    from runtime.data_cli import add_commands as add_data_commands

    add_data_commands(sub)  # export, report, compare
    from runtime import shell
    from runtime.demo import cli as demo_cli

    demo_cli.add_parser(sub)
    shell.add_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return _dispatch(args)
    except ConfigError as exc:
        print("motionbench: invalid configuration, nothing started:", file=sys.stderr)
        for line in exc.problems:
            print(f"  {line}", file=sys.stderr)
        return 2
    except MotionbenchError as exc:
        print(f"motionbench: {exc}", file=sys.stderr)
        # a run that could not start (a refused --inject, an output it cannot write, a rig that
        # does not come up) exits 2 like any other error of a run, as the README says
        return 2 if args.command == "run" else 1
    except BrokenPipeError:  # `motionbench analyze X | head`: the reader left; no traceback
        # whatever ran has cleaned up on its way out (a run's runtime closes in its finally);
        # stdout goes to /dev/null so that the interpreter's last flush does not fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # as a tool killed by SIGPIPE


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "presets":
        return _copy_presets(args.copy) if args.copy else _presets()
    from runtime.data_cli import COMMANDS as DATA_COMMANDS, dispatch as dispatch_data

    if args.command in DATA_COMMANDS:
        return dispatch_data(args)
    if args.command == "check":
        return _check(args)
    if args.command == "run":
        return _run(args)
    if args.command == "analyze":
        return _analyze(args)
    if args.command == "virtual-drives":
        from runtime.virtual.__main__ import run_virtual_drives

        return run_virtual_drives(args.ifname, args.rig, args.product_code, args.no_complete_access,
                                  args.create_veth)
    if args.command == "serve":
        import asyncio

        from runtime.daemon import serve

        asyncio.run(serve(args.rig, args.socket))
        return 0
    if args.command == "demo":
        from runtime.demo import cli as demo_cli

        if not demo_cli.wants_console(args):
            return demo_cli.run(args)
    if args.command in ("status", "stop", "estop", "reset", "shutdown"):
        from runtime import shell

        return shell.run(args)
    if args.command in ("console", "demo"):
        from console.cli import run as run_console  # lazy: the one import of the console
        from runtime.presets import load_preset

        if args.command == "demo":  # `motionbench demo NAME`: the console, with the demo playing
            return run_console(demo_cli.console_args(args), load_preset)
        return run_console(args, load_preset)  # the console may not import the course's checks itself
    raise AssertionError(args.command)


def _presets() -> int:
    from runtime.config.load import list_presets, presets_dir

    found = list_presets()
    if not found:
        print(f"no presets in {presets_dir()}", file=sys.stderr)
        return 1
    width = max(len(name) for _, name, _ in found)
    for _path, name, description in found:
        print(f"{name:<{width}}  {description}")
    return 0


def _copy_presets(folder: Path) -> int:
    from runtime.config.shipped import copy_presets

    copied, kept = copy_presets(folder)
    print(f"copied {len(copied)} files to {folder}" + (f", kept {len(kept)} already there" if kept else ""))
    print(f"use them with: MOTIONBENCH_PRESETS={folder} motionbench presets")
    return 0


def _check(args: argparse.Namespace) -> int:
    from runtime.config.schema import unused_settings
    from runtime.presets import load_preset

    exp = load_preset(args.preset, args.rig, tuple(args.overrides))
    print(f"{exp.preset_path}: ok ({exp.preset.kind} experiment on rig {exp.rig.name}, "
          f"{exp.preset.duration_s} s at {1 / exp.rig.period_s:g} Hz)")
    for note in unused_settings(exp.preset):
        print(f"  note: {note}")
    return 0


def _analyze(args: argparse.Namespace) -> int:
    import json

    from runtime.design.analysis import analyze, format_analysis
    from runtime.design.models import load_plant_params
    from runtime.presets import load_preset

    experiment = load_preset(args.preset, args.rig, tuple(args.overrides))
    plant = load_plant_params(args.model) if args.model else None
    result = analyze(experiment, plant)
    print(json.dumps(result.as_dict(), indent=2) if args.json else format_analysis(result))
    if args.png is not None and result.covered:
        from runtime.design.analysis_figure import save_figure

        save_figure(result, args.png)
        print(f"figure: {args.png}")
    return 0 if result.covered else 2


def _run(args: argparse.Namespace) -> int:
    if not args.headless:
        print("motionbench run: add --headless (the console, `motionbench console`, runs presets interactively)",
              file=sys.stderr)
        return 2
    from runtime.headless import run_headless

    code, _summary = run_headless(args.preset, rig=args.rig, overrides=tuple(args.overrides), save=args.save,
                                  summary_path=args.summary, as_fast_as_possible=args.as_fast_as_possible,
                                  connect_url=args.connect, model_path=args.model,
                                  injections=tuple(args.injections), baseline=not args.no_baseline)
    return code


if __name__ == "__main__":
    sys.exit(main())
