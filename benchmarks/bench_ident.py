"""Identification budgets (issue 5: "a full identification run ... well under a minute of
wall time headless"), printed as a table; never asserted.

1. excitation design: the low-crest multisine of identify-multisine (200 clipping iterations);
2. the per-cycle cost of the chain with the excitation against the same chain without;
3. each identification preset headless, as fast as possible: the whole command (loop process,
   recording, FRF, both fits, model file, figure, the merge into the .rrd), and the analysis
   part of it (from the end of the run to the saved model and figure).

Run: python benchmarks/bench_ident.py [--presets identify-multisine identify-prbs identify-mimo]
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from array import array
from pathlib import Path

from runtime import channels as ch
from runtime.backends.base import Sensors
from runtime.experiment import ExperimentChain
from runtime.headless import run_headless
from runtime.ident.design import build_excitation
from runtime.presets import load_preset


def design_s(preset: str) -> float:
    settings = load_preset(preset).preset.excitation
    t0 = time.perf_counter()
    build_excitation(settings, 1e-3)
    return time.perf_counter() - t0


def chain_us(preset: str, cycles: int = 50_000) -> float:
    chain = ExperimentChain(load_preset(preset, overrides=("duration_s=3600",)))
    s, row = Sensors(), array("d", [0.0] * len(ch.CHANNELS))
    chain.start(s)
    t0 = time.perf_counter_ns()
    for k in range(cycles):
        chain.step(k * 1e-3, s, row)
    return (time.perf_counter_ns() - t0) / cycles / 1000.0


def identification_run(preset: str) -> tuple[float, float, float]:
    """(wall s of the whole command, analysis s, simulated s)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        _, summary = run_headless(preset, save=Path(tmp) / "id.rrd", summary_path=Path(tmp) / "id.json",
                                  as_fast_as_possible=True, out=open(os.devnull, "w"))
        wall = time.perf_counter() - t0
    return wall, summary["identification"]["analysis_s"], summary["duration_s"]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--presets", nargs="+", default=["identify-multisine", "identify-prbs", "identify-mimo"])
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.python_implementation()} "
          f"{platform.python_version()}, {platform.platform()}")
    print()
    print(f"{'measure':62s} {'value':>12s}  budget")
    print(f"{'multisine design, 819 lines, low crest (identify-multisine)':62s} {design_s('identify-multisine'):10.3f} s")
    with_exc, without = chain_us("identify-multisine"), chain_us("velocity-pi")
    print(f"{'chain step with excitation / velocity-pi without':62s} {with_exc:5.2f} / {without:4.2f} us")
    for preset in args.presets:
        wall, analysis, simulated = identification_run(preset)
        print(f"{preset + ': headless command, as fast as possible':62s} {wall:10.1f} s  < 60 s "
              f"({simulated:g} s simulated)")
        print(f"{'  of which FRF + fits + model + figure + .rrd merge':62s} {analysis:10.1f} s")


if __name__ == "__main__":
    main()
