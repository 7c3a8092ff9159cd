"""Runtime budgets (DESIGN section 9), printed as a table; never asserted.

1. the simulated full cycle (plant, cascade PID, filters, safety, publish) in-process:
   microseconds per cycle and the real-time factor at 1 kHz; also on sim-paper-bending,
   whose bending mode adds two states to the plant's generated step;
2. a headless as-fast-as-possible run end to end (loop process + forwarder + .rrd);
3. the forwarder's CPU per second of a 1 kHz run (1000 rows of every channel into an .rrd);
4. loop lateness at 1 kHz in real-time mode for `--rt-seconds` (default 30 s).

Run: python benchmarks/bench_runtime.py [--rt-seconds 30] [--cycles 200000]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import tempfile
import time
from multiprocessing import Pipe
from pathlib import Path

from runtime.backends import make_backend
from runtime.channels import CHANNELS
from runtime.headless import run_headless
from runtime.loop.control import ControlBlock
from runtime.loop.cycle import Loop
from runtime.presets import load_preset
from runtime.telemetry.events import EventRing
from runtime.telemetry.forwarder import Forwarder, ForwarderConfig
from runtime.telemetry.ring import SignalRing


def cycle_cost(preset: str, cycles: int, repeats: int = 5, rig: str | None = None) -> list[float]:
    """µs per call of Loop.cycle with a running experiment; the ring is drained between repeats."""
    exp = load_preset(preset, rig, overrides=("duration_s=3600",))
    ring = SignalRing.create(CHANNELS, 1 << 18)
    events, control = EventRing.create(256), ControlBlock.create()
    parent, child = Pipe()
    loop = Loop(make_backend(exp.rig), exp.rig, ring, events, control, child, True, False)
    loop.backend.open()
    loop._cmd_start(exp)  # noqa: SLF001 - the benchmark drives the cycle directly
    results = []
    try:
        for _ in range(repeats):
            ring.read_available(ring.capacity)
            n = min(cycles, ring.capacity - 1)
            t0 = time.perf_counter_ns()
            for _ in range(n):
                loop.cycle(0, 0.0)
            results.append((time.perf_counter_ns() - t0) / n / 1000.0)
    finally:
        for shm in (ring, events):
            shm.close()
            shm.unlink()
        control.close()
    return results


def headless_factor(preset: str, seconds: float) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        _, summary = run_headless(preset, save=Path(tmp) / "b.rrd", as_fast_as_possible=True,
                                  overrides=(f"duration_s={seconds}",), out=open(os.devnull, "w"))
        wall = time.perf_counter() - t0
    return summary["duration_s"] / wall, wall


def forwarder_cost(laps: int = 12, rows_per_lap: int = 1000) -> tuple[float, float]:
    """(median wall seconds of one drain, process CPU seconds per lap) of the forwarder
    draining `rows_per_lap` rows of every channel into an .rrd: one lap is one second of a
    1 kHz run. The CPU is the whole process's, rerun's encoder and writer threads and the
    final flush included, as the forwarder process of a run spends it."""
    ring, events = SignalRing.create(CHANNELS, 1 << 12), EventRing.create(64)
    row = ring.new_row()
    walls, pushing = [], 0.0
    start = time.process_time()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            fw = Forwarder(ring, events, ForwarderConfig(save_path=Path(tmp) / "f.rrd"), 1e-3)
            for lap in range(laps):
                p0 = time.thread_time()  # the loop's side, not the forwarder's: taken off below
                for i in range(rows_per_lap):
                    cycle = lap * rows_per_lap + i
                    for k in range(len(row)):
                        row[k] = math.sin(0.01 * cycle + k)  # changing values, as a run has
                    row[0], row[1] = cycle, cycle * 1e-3
                    ring.push(row)
                pushing += time.thread_time() - p0
                t0 = time.perf_counter()
                fw.drain_once()
                walls.append(time.perf_counter() - t0)
            fw.stop()
        cpu = time.process_time() - start - pushing
    finally:
        for shm in (ring, events):
            shm.close()
            shm.unlink()
    return statistics.median(walls), cpu / laps


def realtime_lateness(preset: str, seconds: float) -> dict:
    _, summary = run_headless(preset, overrides=(f"duration_s={seconds}",), out=open(os.devnull, "w"))
    return summary["timing"] | {"dropped": summary["dropped_rows"]}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rt-seconds", type=float, default=30.0)
    parser.add_argument("--cycles", type=int, default=100_000)
    parser.add_argument("--afap-seconds", type=float, default=60.0)
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
          f"{platform.python_version()}, {platform.platform()}")
    print()
    print(f"{'measure':58s} {'value':>14s}  budget")
    for preset, rig in (("velocity-pi", None), ("position-cascade", None), ("velocity-pi", "sim-paper-bending")):
        costs = cycle_cost(preset, args.cycles, rig=rig)
        best, med = min(costs), statistics.median(costs)
        name = preset + (f", {rig}" if rig else "")
        print(f"{'full cycle, in process, ' + name + ' (best / median)':58s} {best:6.2f} / {med:5.2f} us  <= 5 us")
        print(f"{'  real-time factor at 1 kHz (best)':58s} {1000.0 / best:13.0f}x  >= 200x")
    factor, wall = headless_factor("velocity-pi", args.afap_seconds)
    print(f"{'headless run as fast as possible, end to end (+ .rrd)':58s} {factor:13.0f}x  ({args.afap_seconds:g} s simulated in {wall:.1f} s)")
    wall_s, cpu_s = forwarder_cost()
    print(f"{f'forwarder, 1 s of 1 kHz ({len(CHANNELS)} channels) into an .rrd: CPU':58s} {cpu_s * 100:11.1f} %   <= 5 % of a core")
    print(f"{'  wall time per drain of those 1000 rows':58s} {wall_s * 1e3:11.1f} ms")
    timing = realtime_lateness("velocity-pi", args.rt_seconds)
    print(f"{f'1 kHz real-time loop, {args.rt_seconds:g} s: lateness p50':58s} {timing['lateness_p50_us']:11.1f} us")
    print(f"{'  lateness p99':58s} {timing['lateness_p99_us']:11.1f} us  <= 50 us")
    print(f"{'  lateness max':58s} {timing['lateness_max_us']:11.1f} us")
    print(f"{'  compute p50 / p99':58s} {timing['compute_p50_us']:5.1f} / {timing['compute_p99_us']:4.1f} us")
    print(f"{'  overruns (period > 1.5 T) / dropped rows':58s} {timing['overruns']:>8d} / {timing['dropped']}  0")
    print(f"{'  real-time mode':58s} {timing['realtime_mode']}")


if __name__ == "__main__":
    main()
