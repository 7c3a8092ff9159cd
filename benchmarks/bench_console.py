"""Console budgets (DESIGN section 9, issue 13.8), printed as tables beside their floors; never asserted.

1. the console's CPU during a run at 80x24 and 120x40 (10 Hz status, the Run view with its
   live plots), in its own process over a steady window (start-up excluded); floor: a bare
   Textual app redrawing a screen of the same size at the same rate;
2. keypress to screen during a run: `motionbench console` on a real pty, `p` pressed and
   the time until the terminal has received the redrawn screen that answers it (p50, p90);
   floors: a bare Textual app on a pty (a key changes a label), a raw pty echo;
3. the loop's wake-up lateness (p50, p99, max) and overruns during a run at 1 kHz,
   without a console and with one attached, from the run's recording (every cycle).

Budgets: console <= 15 % of a core at 120x40; keypress p90 < 100 ms on an idle machine
(the machine's load average is printed beside the figures); attaching the console raises
lateness p99 by <= 20 %.

Run: python benchmarks/bench_console.py [--seconds 10] [--presses 40]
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

from pty_keys import PtyProgram, bare_textual_keys, echo_keys, key_latencies  # beside this script
from runtime.errors import CommandRefused
from runtime.ipc.client import RuntimeClient
from runtime.telemetry.readback import read_recording

CONSOLE_CHILD = r"""
import sys, time
from pathlib import Path
from console.app import ConsoleApp

socket_path, seconds, out = Path(sys.argv[1]), float(sys.argv[2]), Path(sys.argv[3])
size = (int(sys.argv[4]), int(sys.argv[5]))
drawn = [0]                                # statuses drawn: a starved console draws fewer
on_status_update = ConsoleApp.on_status_update
def counted(self, message):
    drawn[0] += 1
    on_status_update(self, message)
ConsoleApp.on_status_update = counted

async def measure(pilot):
    app = pilot.app
    while not app.view.connected:
        await pilot.pause(0.05)
    out.with_suffix(".ready").touch()      # attached: the bench starts the run now
    while app.view.state == "idle":        # the run has started (or already tripped)
        await pilot.pause(0.05)
    await pilot.press("2")                 # the run view: plots redrawn at every status
    await pilot.pause(2.0)                 # past start-up
    cpu0, wall0, drawn0 = time.process_time(), time.monotonic(), drawn[0]
    await pilot.pause(seconds)
    cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
    out.write_text(f"{cpu} {wall} {drawn[0] - drawn0}")
    while True:                            # stay attached (heartbeating) until the bench ends us
        await pilot.pause(1.0)

ConsoleApp(socket_path, save_dir=None).run(headless=True, size=size, auto_pilot=measure)
"""

BARE_CHILD = r"""
import sys, time
from pathlib import Path
from textual.app import App
from textual.widgets import Static

seconds, out, size = float(sys.argv[1]), Path(sys.argv[2]), (int(sys.argv[3]), int(sys.argv[4]))

class Bare(App):
    # the floor: every cell of a screen this size new at 10 Hz, one Static, no logic
    def compose(self):
        yield Static(id="all")
    def on_mount(self):
        self.tick = 0
        self.set_interval(0.1, self.redraw)
    def redraw(self):
        self.tick += 1
        row = "".join(chr(0x41 + (self.tick + i) % 26) for i in range(size[0]))
        self.query_one(Static).update("\n".join([row] * size[1]))

async def measure(pilot):
    await pilot.pause(2.0)
    cpu0, wall0 = time.process_time(), time.monotonic()
    await pilot.pause(seconds)
    out.write_text(f"{time.process_time() - cpu0} {time.monotonic() - wall0}")
    pilot.app.exit()

Bare().run(headless=True, size=size, auto_pilot=measure)
"""

SIZES = ((80, 24), (120, 40))
"""Terminal sizes measured: the lab's SSH window, and a large one (its plots are taller)."""

PLOT_SETS = ("velocity", "position", "torque")
"""The Run view's plot groups in the order `p` cycles them."""


def start_server(folder: Path) -> tuple[subprocess.Popen, Path]:
    sock = folder / "rt.sock"
    proc = subprocess.Popen([sys.executable, "-m", "runtime", "serve", "--socket", str(sock)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 60
    while not sock.exists():
        if time.monotonic() > deadline or proc.poll() is not None:
            raise SystemExit("the runtime server did not come up")
        time.sleep(0.05)
    return proc, sock


def start_run(client: RuntimeClient, save: Path | None, seconds: float) -> Path | None:
    """Start velocity-pi for `seconds`; the path the runtime records to (it never overwrites)."""
    reply = client.call("start", preset="velocity-pi", set={"duration_s": seconds},
                        save=str(save) if save else None)
    return Path(reply["save"]) if reply.get("save") else None


def wait_ended(client: RuntimeClient, seconds: float) -> dict:
    deadline = time.monotonic() + seconds + 60
    while not (status := client.call("status")).get("run", {}).get("ended"):
        if time.monotonic() > deadline:
            raise SystemExit(f"the run did not end: {status}")
        time.sleep(0.2)
    return status


def lateness_stats(save: Path, status: dict) -> dict[str, float]:
    """Lateness statistics of every cycle of a recorded run; a run that recorded no timing
    (it ended at once, or the loop died) is said in words, not a KeyError."""
    signals = read_recording(save).signals
    if "timing.lateness_us" not in signals:
        run = status.get("run", {})
        raise SystemExit(f"{save}: no loop timing recorded (channels: {sorted(signals) or 'none'}); the run "
                         f"ended tripped={run.get('tripped')} fault={status.get('fault')}")
    lateness = signals["timing.lateness_us"]
    return {"p50": float(np.percentile(lateness, 50)), "p99": float(np.percentile(lateness, 99)),
            "max": float(lateness.max()), "overruns": float(status["run"].get("overruns", 0)),
            "cycles": float(len(lateness)), "tripped": float(bool(status["run"].get("tripped")))}


def run_once(client: RuntimeClient, save: Path, seconds: float) -> dict[str, float]:
    """One velocity-pi run of `seconds` at 1 kHz; lateness statistics from its recording."""
    used = start_run(client, save, seconds)
    status = wait_ended(client, seconds)
    settle(client)
    return lateness_stats(used or save, status)


def settle(client: RuntimeClient, timeout_s: float = 60.0) -> None:
    """Back to idle for the next case: a run tripped on this loaded machine (an overrun
    streak, say; the table says so) is reset once the bench has coasted to standstill."""
    deadline = time.monotonic() + timeout_s
    while (state := client.call("status")["state"]) != "idle":
        if time.monotonic() > deadline:
            raise SystemExit(f"the runtime did not come back to idle (state {state})")
        if state == "tripped":
            try:
                client.call("reset")
            except CommandRefused:  # still coasting: reset needs standstill
                pass
        time.sleep(0.2)


def wait_file(path: Path, child: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        if child.poll() is not None or time.monotonic() > deadline:
            log = path.parent / "console_child.log"
            raise SystemExit(f"the measuring child did not write {path.name} (exit {child.poll()}): "
                             f"{log.read_text()[-2000:] if log.exists() else ''}")
        time.sleep(0.05)


def with_console(client: RuntimeClient, sock: Path, folder: Path, seconds: float,
                 size: tuple[int, int]) -> tuple[dict, float, float]:
    """The run's lateness with a console attached at `size`; the console's CPU in % of a
    core and in ms per status it drew."""
    out = folder / f"console_cpu_{size[0]}x{size[1]}.txt"
    child = subprocess.Popen([sys.executable, "-c", CONSOLE_CHILD, str(sock), str(seconds - 3.0), str(out),
                              str(size[0]), str(size[1])], stdout=subprocess.DEVNULL,
                             stderr=open(folder / "console_child.log", "wb"))
    try:
        wait_file(out.with_suffix(".ready"), child, 120)  # attached and heartbeating before the run
        stats = run_once(client, folder / f"with-{size[0]}x{size[1]}.rrd", seconds)
        wait_file(out, child, 120)
    finally:  # a failed run must not leave the console behind
        child.terminate()
        child.wait(30)
    cpu_s, wall_s, drawn = map(float, out.read_text().split())
    return stats, 100.0 * cpu_s / wall_s, 1000.0 * cpu_s / max(drawn, 1.0)


def bare_cpu(folder: Path, seconds: float, size: tuple[int, int]) -> float:
    out = folder / f"bare_cpu_{size[0]}x{size[1]}.txt"
    subprocess.run([sys.executable, "-c", BARE_CHILD, str(seconds), str(out), str(size[0]), str(size[1])],
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=seconds + 120, check=True)
    cpu_s, wall_s = map(float, out.read_text().split())
    return 100.0 * cpu_s / wall_s


def console_keys(client: RuntimeClient, sock: Path, folder: Path, presses: int) -> dict[str, list[float]]:
    """`p` on the Run view of `motionbench console`, at rest and during a run: seconds
    until its answer, the next group highlighted on the `plots (p):` line, has reached the
    terminal (the name in reverse video: the escape sequence's `m`, the name, a reset)."""
    env = {**os.environ, "TERM": "xterm-256color", "LANG": "C.UTF-8"}
    env.pop("NO_COLOR", None)
    command = [sys.executable, "-m", "runtime", "console", "--attach", str(sock), "--no-save"]
    answers = [f"m{PLOT_SETS[(i + 1) % 3]}\x1b[0m".encode() for i in range(2 * presses)]
    with PtyProgram(command, env, folder, rows=24, cols=80) as term:
        term.wait_for(b"IDLE", 120)
        term.type(b"2")
        term.wait_for(b"plots (p)", 30)
        at_rest = key_latencies(term, [b"p"] * presses, answers[:presses])
        start_run(client, None, 30.0 + presses * 0.6)
        term.wait_for(b"RUNNING", 30)
        running = key_latencies(term, [b"p"] * presses, answers[presses:])
        if not client.call("status").get("run", {}).get("ended"):
            client.call("abort")
        settle(client)
    return {"at rest": at_rest, "during a run": running}


def percentiles(values: list[float]) -> str:
    if not values:
        return "- | -"
    p50, p90 = np.percentile(np.array(values) * 1000.0, [50, 90])
    return f"{p50:.0f} | {p90:.0f}"


def load_average() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} {five:.2f} {fifteen:.2f}"


def measure(args: argparse.Namespace, folder: Path) -> dict:
    """Every figure of the tables: runs against one runtime server, floors in between."""
    figures: dict = {"load_before": load_average()}
    proc, sock = start_server(folder)
    try:
        with RuntimeClient(sock, timeout_s=10.0) as client:
            figures["alone"] = run_once(client, folder / "alone.rrd", args.seconds)
            figures["attached"] = {size: with_console(client, sock, folder, args.seconds, size) for size in SIZES}
            figures["keys"] = console_keys(client, sock, folder, args.presses)
    finally:
        proc.terminate()
        proc.wait(15)
    figures["bare"] = {size: bare_cpu(folder, args.seconds - 3.0, size) for size in SIZES}
    figures["bare_keys"] = bare_textual_keys(folder, args.presses)
    figures["echo_keys"] = echo_keys(folder, args.presses)
    figures["load_after"] = load_average()
    return figures


def report(args: argparse.Namespace, f: dict) -> None:
    print(f"console benchmark on {os.cpu_count()} cores, {args.seconds:g} s runs of velocity-pi at 1 kHz; "
          f"load average (1, 5, 15 min) before {f['load_before']}, after {f['load_after']}\n")
    print("| console during a run | CPU | per status drawn | at 10 Hz | floor: bare Textual app, same size, "
          "10 Hz | budget |")
    print("|---|---|---|---|---|---|")
    for (w, h), (_, cpu_percent, per_status_ms) in f["attached"].items():
        print(f"| {w}x{h} | {cpu_percent:.1f} % of a core | {per_status_ms:.1f} ms | {per_status_ms:.1f} % | "
              f"{f['bare'][(w, h)]:.1f} % | 15 % (at 120x40) |")
    print("\n| keypress to screen, 80x24 | p50 ms | p90 ms | presses answered |")
    print("|---|---|---|---|")
    for name, values in (("motionbench console during a run: p, the plot group", f["keys"]["during a run"]),
                         ("motionbench console at rest: p", f["keys"]["at rest"]),
                         ("floor: bare Textual app on a pty, a key changes a label", f["bare_keys"]),
                         ("floor: raw pty echo round trip", f["echo_keys"])):
        print(f"| {name} | {percentiles(values)} | {len(values)} of {args.presses} |")
    print("\n| case | cycles | lateness p50 us | p99 us | max us | overruns | tripped |")
    print("|---|---|---|---|---|---|---|")
    alone = f["alone"]
    cases = [("no console", alone)] + [(f"console at {w}x{h}", s) for (w, h), (s, *_) in f["attached"].items()]
    for name, s in cases:
        print(f"| {name} | {s['cycles']:.0f} | {s['p50']:.1f} | {s['p99']:.1f} | {s['max']:.0f} | "
              f"{s['overruns']:.0f} | {bool(s['tripped'])} |")
    for (w, h), (stats, *_) in f["attached"].items():
        change = 100.0 * (stats["p99"] / alone["p99"] - 1.0) if alone["p99"] > 0 else float("nan")
        print(f"\nlateness p99 change with a console at {w}x{h}: {change:+.1f} % (budget +20 %)", end="")
    print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="length of each run (s)")
    parser.add_argument("--presses", type=int, default=40, help="key presses per latency case")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        report(args, measure(args, Path(tmp)))


if __name__ == "__main__":
    main()
