"""Console budgets (DESIGN section 9), printed as a table; never asserted.

1. the console's CPU use at its refresh rate (10 Hz status, run view with live plots),
   measured in the console's own process over a steady window (startup excluded);
2. the loop's wake-up lateness (p50, p99, max) and overruns during a run at 1 kHz,
   without a console and with one attached, from the run's recording (every cycle).

Budget: console <= 15 % of a core; attaching it raises lateness p99 by <= 20 %.

Run: python benchmarks/bench_console.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from runtime.ipc.client import RuntimeClient
from runtime.telemetry.readback import read_recording

CONSOLE_CHILD = r"""
import sys, time, resource
from pathlib import Path
from console.app import ConsoleApp

socket_path, seconds, out = Path(sys.argv[1]), float(sys.argv[2]), Path(sys.argv[3])
size = (int(sys.argv[4]), int(sys.argv[5]))

async def measure(pilot):
    app = pilot.app
    while not app.view.connected:
        await pilot.pause(0.05)
    await pilot.press("2")                 # the run view: plots redrawn at every status
    await pilot.pause(2.0)                 # past start-up
    cpu0, wall0 = time.process_time(), time.monotonic()
    await pilot.pause(seconds)
    cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
    out.write_text(f"{cpu} {wall}")
    while True:                            # stay attached (heartbeating) until the bench ends us
        await pilot.pause(1.0)

ConsoleApp(socket_path, save_dir=None).run(headless=True, size=size, auto_pilot=measure)
"""


def start_server(folder: Path) -> tuple[subprocess.Popen, Path]:
    sock = folder / "rt.sock"
    proc = subprocess.Popen([sys.executable, "-m", "runtime", "serve", "--socket", str(sock)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 30
    while not sock.exists():
        if time.monotonic() > deadline or proc.poll() is not None:
            raise SystemExit("the runtime server did not come up")
        time.sleep(0.05)
    return proc, sock


def run_once(client: RuntimeClient, save: Path, seconds: float) -> dict[str, float]:
    """One velocity-pi run of `seconds` at 1 kHz; lateness statistics from its recording."""
    client.call("start", preset="velocity-pi", set={"duration_s": seconds}, save=str(save))
    deadline = time.monotonic() + seconds + 30
    while not (status := client.call("status")).get("run", {}).get("ended"):
        if time.monotonic() > deadline:
            raise SystemExit(f"the run did not end: {status}")
        time.sleep(0.2)
    lateness = read_recording(save).signals["timing.lateness_us"]
    return {"p50": float(np.percentile(lateness, 50)), "p99": float(np.percentile(lateness, 99)),
            "max": float(lateness.max()), "overruns": float(status["run"].get("overruns", 0)),
            "cycles": float(len(lateness)), "tripped": float(bool(status["run"].get("tripped")))}


SIZES = ((80, 24), (120, 40))
"""Terminal sizes measured: the lab's SSH window, and a large one (its plots are taller)."""


def with_console(client: RuntimeClient, sock: Path, folder: Path, seconds: float,
                 size: tuple[int, int]) -> tuple[dict, float]:
    out = folder / f"console_cpu_{size[0]}x{size[1]}.txt"
    child = subprocess.Popen([sys.executable, "-c", CONSOLE_CHILD, str(sock), str(seconds - 3.0), str(out),
                              str(size[0]), str(size[1])], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(2.0)  # the console attaches and heartbeats before the run starts
        stats = run_once(client, folder / f"with-{size[0]}x{size[1]}.rrd", seconds)
    finally:  # a failed run must not leave the console behind
        child.terminate()
        child.wait(30)
    cpu_s, wall_s = map(float, out.read_text().split())
    return stats, 100.0 * cpu_s / wall_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="length of each run (s)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        proc, sock = start_server(folder)
        try:
            with RuntimeClient(sock, timeout_s=10.0) as client:
                alone = run_once(client, folder / "alone.rrd", args.seconds)
                attached = {size: with_console(client, sock, folder, args.seconds, size) for size in SIZES}
        finally:
            proc.terminate()
            proc.wait(15)
    print(f"console benchmark on {os.cpu_count()} cores, {args.seconds:g} s runs of velocity-pi at 1 kHz\n")
    print("| case | cycles | lateness p50 us | p99 us | max us | overruns | tripped |")
    print("|---|---|---|---|---|---|---|")
    cases = [("no console", alone)] + [(f"console at {w}x{h}", stats) for (w, h), (stats, _) in attached.items()]
    for name, s in cases:
        print(f"| {name} | {s['cycles']:.0f} | {s['p50']:.1f} | {s['p99']:.1f} | {s['max']:.0f} | "
              f"{s['overruns']:.0f} | {bool(s['tripped'])} |")
    print("\n| budget | measured | limit |\n|---|---|---|")
    for (w, h), (stats, cpu_percent) in attached.items():
        change = 100.0 * (stats["p99"] / alone["p99"] - 1.0) if alone["p99"] > 0 else float("nan")
        print(f"| console CPU at 10 Hz refresh, {w}x{h} | {cpu_percent:.1f} % of a core | 15 % |\n"
              f"| lateness p99 change with a console, {w}x{h} | {change:+.1f} % | +20 % |")


if __name__ == "__main__":
    main()
