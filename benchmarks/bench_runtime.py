"""Runtime budgets (DESIGN section 9), printed as a table; never asserted.

1. the simulated full cycle (plant, cascade PID, filters, safety, publish) in-process:
   microseconds per cycle and the real-time factor at 1 kHz; also on sim-paper-bending,
   whose bending mode adds two states to the plant's generated step; beside it the floor,
   a single-function cycle of the same arithmetic (benchmarks/reference_cycle.py), measured
   in alternating short windows with the project's, and the ratio;
2. a headless as-fast-as-possible run end to end (loop process + forwarder + .rrd);
3. the forwarder's CPU per second of a 1 kHz run (1000 rows of every channel into an .rrd);
4. loop lateness at 1 kHz in real-time mode: a bare loop (the same real-time set-up and
   the same sleep, nothing else) and the project's headless run in alternating windows,
   without and with a spin before the deadline (rig `realtime.spin_us`), and the ratios.

On a loaded machine the cycle costs are the least of many short windows (the windows
nobody else's process interrupted) and the lateness the median of the windows' p99.

Run: python benchmarks/bench_runtime.py [--rt-seconds 30] [--spin-us 150]
"""

from __future__ import annotations

import argparse
import gc
import math
import multiprocessing as mp
import os
import platform
import statistics
import sys
import tempfile
import time
from array import array
from multiprocessing import Pipe
from pathlib import Path

import yaml

from runtime.backends import make_backend
from runtime.channels import CHANNELS
from runtime.headless import run_headless
from runtime.loop.control import ControlBlock
from runtime.loop.cycle import Loop
from runtime.presets import load_preset
from runtime.telemetry.events import EventRing
from runtime.telemetry.forwarder import Forwarder, ForwarderConfig
from runtime.telemetry.ring import SignalRing

sys.path.insert(0, str(Path(__file__).parent))
from reference_cycle import make_reference_cycle  # noqa: E402

WINDOW_CYCLES = 50  # short windows: on a loaded machine most are never interrupted
WARM_UP_CYCLES = 500  # of the bare loop, not measured


def _project_cycle(preset: str, rig: str | None) -> tuple[object, SignalRing, list]:
    """Loop.cycle of a running experiment, as the loop process runs it (with the injector)."""
    from runtime.backends.faults import FaultInjector

    exp = load_preset(preset, rig, overrides=("duration_s=3600",))
    ring = SignalRing.create(CHANNELS, 1 << 12)
    events, control = EventRing.create(256), ControlBlock.create()
    loop = Loop(FaultInjector(make_backend(exp.rig)), exp.rig, ring, events, control, Pipe()[1], True, False)
    loop.backend.open()
    loop._cmd_start(exp)  # noqa: SLF001 - the benchmark drives the cycle directly
    return loop.cycle, ring, [events, control]


def cycle_costs(cases: list[tuple[str, str | None]], windows: int) -> dict[str, float]:
    """µs per cycle, the least of `windows` alternating windows of WINDOW_CYCLES cycles,
    for the reference cycle ("reference") and each (preset, rig); GC frozen and off as in
    the loop process."""
    rings, others = [], []
    reference_ring = SignalRing.create(CHANNELS, 1 << 12)
    rings.append(reference_ring)
    reference = make_reference_cycle(load_preset("velocity-pi"), reference_ring)
    runs = {"reference": (lambda: reference(), None)}
    for preset, rig in cases:
        step, ring, extra = _project_cycle(preset, rig)
        rings.append(ring)
        others += extra
        runs[preset + (f", {rig}" if rig else "")] = (lambda step=step: step(0, 0.0), ring)
    best = dict.fromkeys(runs, math.inf)
    gc.collect()
    gc.freeze()
    gc.disable()
    clock = time.perf_counter_ns
    try:
        for window in range(windows):
            for name, (one, ring) in runs.items():
                if ring is not None and window % 40 == 0:
                    ring.read_available(ring.capacity)  # the forwarder's part, outside the timing
                t0 = clock()
                for _ in range(WINDOW_CYCLES):
                    one()
                best[name] = min(best[name], (clock() - t0) / WINDOW_CYCLES / 1000.0)
    finally:
        gc.enable()
        for shm in rings + [o for o in others if isinstance(o, EventRing)]:
            shm.close()
            shm.unlink()
        for o in others:
            if isinstance(o, ControlBlock):
                o.close()
    return best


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


def ring_push_cost(windows: int = 7) -> tuple[float, float]:
    """SignalRing.push of one row of every channel, and its floor: the same row copied
    into the same shared memory by one bare memoryview slice assignment (no index, no
    publish); least of `windows`."""
    import timeit

    ring = SignalRing.create(CHANNELS, 1 << 14)
    try:
        row = ring.new_row()
        data, width = ring._data, len(CHANNELS)  # noqa: SLF001 - the memory push writes
        n = ring.capacity // 4
        names = {"push": ring.push, "row": row, "data": data, "width": width}
        push = min(timeit.repeat("push(row)", number=n, repeat=windows, globals=names)) / n
        floor = min(timeit.repeat("data[0:width] = row", number=n, repeat=windows, globals=names)) / n
        return push, floor
    finally:
        ring.close()
        ring.unlink()


def _bare_loop(period_ns: int, spin_ns: int, cycles: int, conn) -> None:  # noqa: ANN001
    """In a spawned process: the loop process's real-time set-up and sleep, and nothing else."""
    from runtime.loop.realtime import enter_realtime, now_ns, sleep_until

    report = enter_realtime()
    lateness = array("d", bytes(8 * cycles))
    deadline = now_ns() + period_ns
    for _ in range(WARM_UP_CYCLES):  # the project's loop, too, cycles idle before a run starts
        sleep_until(deadline, spin_ns)
        deadline += period_ns
    for k in range(cycles):
        sleep_until(deadline, spin_ns)
        lateness[k] = (now_ns() - deadline) / 1000.0
        deadline += period_ns
        if now_ns() > deadline:  # more than a period behind: skip, as the loop does
            deadline = now_ns() + period_ns
    conn.send((report.mode, lateness.tobytes()))


def bare_lateness(period_s: float, spin_us: float, seconds: float) -> dict:
    import numpy as np

    parent, child = mp.get_context("spawn").Pipe()
    cycles = round(seconds / period_s)
    process = mp.get_context("spawn").Process(target=_bare_loop, args=(round(period_s * 1e9),
                                                                        round(spin_us * 1000), cycles, child))
    process.start()
    try:
        mode, raw = parent.recv()
    finally:
        process.join(10)
        if process.is_alive():
            process.kill()
    lateness = np.frombuffer(raw, dtype=np.float64)
    p50, p99 = np.percentile(lateness, [50, 99])
    return {"p50": p50, "p99": p99, "max": lateness.max(), "mode": mode}


def project_lateness(preset: str, rig_path: Path, seconds: float) -> dict:
    _, summary = run_headless(preset, rig=str(rig_path), overrides=(f"duration_s={seconds}",),
                              out=open(os.devnull, "w"))
    t = summary["timing"]
    return {"p50": t["lateness_p50_us"], "p99": t["lateness_p99_us"], "max": t["lateness_max_us"],
            "mode": t["realtime_mode"], "compute_p99": t["compute_p99_us"], "overruns": t["overruns"],
            "dropped": summary["dropped_rows"]}


def rig_with_spin(folder: Path, spin_us: float) -> Path:
    from runtime.config.load import presets_dir

    data = yaml.safe_load((presets_dir() / "rigs" / "sim-paper.yaml").read_text())
    data["realtime"] = {"spin_us": float(spin_us)}
    path = folder / f"sim-paper-spin{spin_us:g}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def lateness_table(seconds: float, spin_us: float, windows: int = 3) -> None:
    """Bare and project loops in alternating windows, for spin 0 and `spin_us`."""
    window_s = max(1.0, seconds / windows)
    print(f"{'1 kHz real-time loop, lateness (median of windows)':42s} {'bare p50/p99/max':>22s}"
          f" {'project p50/p99/max':>22s}  p99 ratio (target <= 1.5)")
    with tempfile.TemporaryDirectory() as tmp:
        for spin in (0.0, spin_us):
            rig = rig_with_spin(Path(tmp), spin)
            bare, project = [], []
            for _ in range(windows):
                bare.append(bare_lateness(1e-3, spin, window_s))
                project.append(project_lateness("velocity-pi", rig, window_s))
            b = {k: statistics.median(w[k] for w in bare) for k in ("p50", "p99", "max")}
            p = {k: statistics.median(w[k] for w in project) for k in ("p50", "p99", "max")}
            label = f"  spin_us {spin:g} ({spin / 10:.0f} % of a core), {windows} x {window_s:g} s"
            print(f"{label:42s} {b['p50']:6.1f} /{b['p99']:6.1f} /{b['max']:6.0f} us"
                  f" {p['p50']:6.1f} /{p['p99']:6.1f} /{p['max']:6.0f} us  {p['p99'] / b['p99']:5.2f}x")
            print(f"{'    project compute p99, overruns, dropped':42s} "
                  f"{statistics.median(w['compute_p99'] for w in project):6.1f} us, "
                  f"{sum(w['overruns'] for w in project)}, {sum(w['dropped'] for w in project)}")
        print(f"{'  real-time mode (bare / project)':42s} {bare[0]['mode']} / {project[0]['mode']}")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rt-seconds", type=float, default=30.0, help="per spin setting and loop, in windows")
    parser.add_argument("--spin-us", type=float, default=150.0, help="the spin shown beside no spin")
    parser.add_argument("--windows", type=int, default=3000, help="cycle-cost windows of 50 cycles")
    parser.add_argument("--afap-seconds", type=float, default=60.0)
    parser.add_argument("--rt-windows", type=int, default=3, help="windows per loop and spin setting")
    parser.add_argument("--only", choices=("cycle", "lateness"), help="one part of the table")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
          f"{platform.python_version()}, {platform.platform()}, load average {os.getloadavg()[0]:.1f}")
    print()
    if args.only == "lateness":
        lateness_table(args.rt_seconds, args.spin_us, args.rt_windows)
        return
    print(f"{'measure':58s} {'value':>14s}  budget")
    cases = [("velocity-pi", None), ("position-cascade", None), ("velocity-pi", "sim-paper-bending"),
             ("velocity-pi", "sim-paper-real")]  # the last: every non-ideality, friction included
    costs = cycle_costs(cases, args.windows)
    floor = costs.pop("reference")
    print(f"{'reference cycle (one function, velocity-pi arithmetic)':58s} {floor:10.2f} us   the floor")
    for name, cost in costs.items():
        print(f"{'full cycle, in process, ' + name:58s} {cost:10.2f} us   <= 3 us, {cost / floor:4.2f}x the floor")
        print(f"{'  real-time factor at 1 kHz':58s} {1000.0 / cost:13.0f}x  >= 300x")
    push, push_floor = ring_push_cost()
    print(f"{f'ring push, one row of {len(CHANNELS)} channels':58s} {push * 1e6:10.2f} us   "
          f"{push / push_floor:4.2f}x a bare slice copy ({push_floor * 1e6:.2f} us)")
    if args.only == "cycle":
        return
    factor, wall = headless_factor("velocity-pi", args.afap_seconds)
    print(f"{'headless run as fast as possible, end to end (+ .rrd)':58s} {factor:13.0f}x  ({args.afap_seconds:g} s simulated in {wall:.1f} s)")
    wall_s, cpu_s = forwarder_cost()
    print(f"{f'forwarder, 1 s of 1 kHz ({len(CHANNELS)} channels) into an .rrd: CPU':58s} {cpu_s * 100:11.1f} %   <= 5 % of a core")
    print(f"{'  wall time per drain of those 1000 rows':58s} {wall_s * 1e3:11.1f} ms")
    print()
    lateness_table(args.rt_seconds, args.spin_us, args.rt_windows)

if __name__ == "__main__":
    main()
