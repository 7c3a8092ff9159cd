"""EtherCAT budgets (DESIGN section 9), printed as a table; never asserted.

Against two virtual drives on a veth pair (their own process, as in production):

1. the cycle cost: one process-data exchange (`EtherCatBackend.write`: outputs packed,
   LRW sent, reply received, WKC checked, inputs decoded), p50 / p99 / max in µs, at a
   1 kHz pace; budget p99 <= 200 µs;
2. the loop's lateness on this backend: a headless velocity-pi run on the virtual rig
   in real-time mode (loop process with SCHED_FIFO where allowed), from its summary.

Needs root (veth pair, raw sockets). Run: python benchmarks/bench_ethercat.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

from runtime.backends.base import Sensors
from runtime.backends.ethercat import EtherCatBackend
from runtime.config.load import load_rig
from runtime.headless import run_headless
from runtime.loop.realtime import now_ns, sleep_until
from runtime.virtual import control, veth

ROOT = Path(__file__).resolve().parents[1]
MASTER, DRIVES = "mbbench0", "mbbench1"


def virtual_rig():  # noqa: ANN201
    rig, _, _ = load_rig(ROOT / "presets" / "rigs" / "ethercat-virtual.yaml")
    virtual = rig.ethercat.virtual.model_copy(update={"drives_ifname": DRIVES, "start": True})
    bus = rig.ethercat.model_copy(update={"interface": MASTER, "virtual": virtual})
    return rig.model_copy(update={"ethercat": bus})


def percentile(values: list[float], share: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(share * (len(ordered) - 1)))]


def exchange_cost(seconds: float) -> list[float]:
    """µs per `write` (send + receive) at a 1 kHz pace with the drives enabled."""
    backend = EtherCatBackend(virtual_rig())
    backend.open()
    sensors, costs = Sensors(), []
    try:
        backend.enable()
        deadline = now_ns()
        for _ in range(int(seconds * 1000)):
            deadline += 1_000_000
            sleep_until(deadline)  # absolute deadlines, as the loop keeps them
            backend.read(sensors)
            start = time.perf_counter_ns()
            backend.write(0.01, 0.0)
            costs.append((time.perf_counter_ns() - start) / 1000.0)
        misses = backend.misses_total
    finally:
        backend.close()
    print(f"  working-counter misses: {misses}")
    return costs


def headless_lateness(tmp: Path) -> dict[str, float]:
    rig_file = tmp / "rig.json"
    rig_file.write_text(virtual_rig().model_dump_json(), encoding="utf-8")
    _, summary = run_headless("velocity-pi", rig=str(rig_file))
    return summary["timing"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="length of the exchange measurement")
    args = parser.parse_args()
    reason = veth.unavailable_reason()
    if reason:
        sys.exit(f"bench_ethercat: {reason}")
    print(f"# EtherCAT against two virtual drives ({platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()})")
    costs = exchange_cost(args.seconds)
    with tempfile.TemporaryDirectory() as tmp:
        timing = headless_lateness(Path(tmp))
    rows = [("exchange send+receive", statistics.median(costs), percentile(costs, 0.99), max(costs), "p99 <= 200"),
            ("loop lateness (velocity-pi, 3 s)", timing["lateness_p50_us"], timing["lateness_p99_us"],
             timing["lateness_max_us"], "p99 <= 50"),
            ("loop compute incl. exchange", timing["compute_p50_us"], timing["compute_p99_us"],
             timing["compute_max_us"], "")]
    print(f"\n| measure | p50 µs | p99 µs | max µs | budget µs |\n|---|---:|---:|---:|---|")
    for name, p50, p99, worst, budget in rows:
        print(f"| {name} | {p50:.1f} | {p99:.1f} | {worst:.1f} | {budget} |")
    print(f"\n{len(costs)} exchanges; loop overruns {timing['overruns']}; real-time: {timing['realtime_mode']}")
    assert not control.running(DRIVES)


if __name__ == "__main__":
    main()
