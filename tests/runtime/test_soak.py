"""The soak (issue 18.2) as a test: 100 mixed start/stop cycles (refused starts, trips,
resets, stops, aborts) against one `motionbench serve` over its socket; it fails when the
server's threads, open files or mapped shared memory grow past idle, or its RSS by more
than benchmarks/soak.py's limit. Today's main left four threads behind per start."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.rt]

SOAK = Path(__file__).resolve().parents[2] / "benchmarks" / "soak.py"


def test_a_hundred_mixed_cycles_leave_nothing_behind() -> None:
    done = subprocess.run([sys.executable, str(SOAK), "--cycles", "100", "--warm-up", "10", "--check"],
                          capture_output=True, text=True, timeout=1200)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "growth per 100 cycles" in done.stdout
