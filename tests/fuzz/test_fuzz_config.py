"""The config fuzzer in the suite: 150 seeded cases (the full run is 2000, see
tests/fuzz/fuzz_config.py and README). No case may end in a traceback or a hang."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fuzz_config import Mutator, fuzz, run_case  # noqa: E402

pytestmark = pytest.mark.slow


def test_150_fuzzed_cases_end_in_a_refusal_or_a_valid_preset() -> None:
    report = fuzz(150, seed=1)
    assert report.failures == 0, report.text()
    assert report.counts.get("refused", 0) > 100  # the mutations do reach the checks


@pytest.mark.parametrize("seed", range(10_000, 10_040))
def test_each_kind_of_special_file_is_refused(seed: int, tmp_path: Path) -> None:
    # the FIFO, device, folder, 10 MB and symlink-loop cases, each bounded in time
    case = Mutator().case(seed)
    case.special = ["fifo-preset", "fifo-rig", "device-rig", "dir-preset", "huge-preset", "huge-rig",
                    "empty-preset", "symlink-loop"][seed % 8]
    outcome, detail = run_case(case, tmp_path)
    assert outcome == "refused", detail
