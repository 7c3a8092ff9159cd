"""Cost of the safety supervisor per cycle (DESIGN section 9: the full simulated cycle
<= 5 us), printed as a table; never asserted.

Rows: the second layer of interlocks (`Supervisor.watch`: encoder plausibility, loop
timing, bus, drive fault, following error, oscillation, soft limits when set) and the
first (`Supervisor.apply`: overspeed, twist, saturation, clamp), on a healthy cycle.

Run: python benchmarks/bench_safety.py [--calls 200000]
"""

from __future__ import annotations

import argparse
import timeit
from array import array

from runtime.backends.base import Sensors
from runtime.channels import CHANNELS
from runtime.config.schema import Limits
from runtime.safety.supervisor import EffectiveLimits, Supervisor


def per_call_us(stmt: str, namespace: dict, calls: int) -> float:
    """Best of 7 repeats, microseconds per call (the least disturbed run)."""
    return min(timeit.repeat(stmt, globals=namespace, number=calls, repeat=7)) / calls * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=200_000)
    calls = parser.parse_args().calls
    rows = []
    for soft in (False, True):
        limits = Limits(torque_limit_nm=0.5, overspeed_rad_s=345.0, twist_limit_rad=0.05,
                        position_min_rad=-100.0 if soft else None, position_max_rad=100.0 if soft else None)
        sup = Supervisor(EffectiveLimits.of(limits), 0.001)
        sup.arm()
        ns = {"sup": sup, "s": Sensors(), "row": array("d", [0.0] * len(CHANNELS))}
        sup.restart(ns["s"])
        label = "with soft limits" if soft else "defaults"
        rows.append((f"watch, {label}, wall clock", per_call_us("sup.watch(1, 0.1, s, 0.0, 0.001, True, row)", ns, calls)))
        rows.append((f"watch, {label}, as fast as possible", per_call_us("sup.watch(1, 0.1, s, 0.0, None, True, row)", ns, calls)))
    rows.append(("apply (clamp, overspeed, twist, saturation)", per_call_us(
        "sup.apply(1, 0.1, 0.0, 0.0, 0.0, 0.1, 0.0)", ns, calls)))
    width = max(len(name) for name, _ in rows)
    print(f"{'supervisor call':<{width}}  us/cycle")
    for name, us in rows:
        print(f"{name:<{width}}  {us:8.3f}")


if __name__ == "__main__":
    main()
