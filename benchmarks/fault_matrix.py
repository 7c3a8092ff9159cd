"""The fault matrix of docs/safety.md: every `--inject` kind on velocity-pi and
position-cascade, on sim-paper and sim-paper-real, as fast as possible and at
wall-clock pace; per case the first interlock, its detection time after the fault,
and how the recording ended (at rest, or torque off at the coasting time limit).

The cases and their judgement are tests/safety/fault_matrix_cases.py, which
tests/safety/test_fault_matrix.py asserts on; this script prints them as the
Markdown table pasted into docs/safety.md.

Run: python benchmarks/fault_matrix.py [--pace afap|wall|both] [--kind KIND ...]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "safety"))

from fault_matrix_cases import Case, Outcome, cases, run_case, table  # noqa: E402

from runtime.errors import MotionbenchError  # noqa: E402


def _run_retrying_start(case: Case) -> Outcome:
    """A case, tried once more if its loop process did not come up (a machine so loaded
    that spawning took longer than the start timeout); any other failure stops the table."""
    try:
        return run_case(case)
    except MotionbenchError as error:
        if "did not come up" not in str(error):
            raise
        print(f"{case.id}: {error}; once more", file=sys.stderr, flush=True)
        return run_case(case)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pace", choices=("afap", "wall", "both"), default="both")
    parser.add_argument("--kind", action="append", help="only these fault kinds (repeatable)")
    args = parser.parse_args()
    paces = {"afap": [True], "wall": [False], "both": [True, False]}[args.pace]
    selected = [c for afap in paces for c in cases(afap) if not args.kind or c.kind in args.kind]
    outcomes = []
    for case in selected:
        outcomes.append(_run_retrying_start(case))
        print(f"{case.id}: done", file=sys.stderr, flush=True)
    print(table(outcomes))


if __name__ == "__main__":
    main()
