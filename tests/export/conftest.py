"""Real recordings for the export, report and compare tests: headless runs of shipped
presets on the simulator, as fast as possible, made once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.export.recordings import SHORT_IDENT, record


@pytest.fixture(scope="session")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("recordings")


@pytest.fixture(scope="session")
def velocity_rrd(recordings: Path) -> Path:
    return record(recordings, "velocity", "velocity-pi", ("duration_s=1.0",))[0]


@pytest.fixture(scope="session")
def notch_pair(recordings: Path) -> tuple[tuple[Path, dict], tuple[Path, dict]]:
    """Lab 5a with its notch prefilter and without (the lesson's comparison), with summaries."""
    return (record(recordings, "notch", "notch-prefilter"),
            record(recordings, "no-notch", "notch-prefilter", ("prefilter=null",)))


@pytest.fixture(scope="session")
def ident_run(recordings: Path) -> tuple[Path, dict]:
    return record(recordings, "ident", "identify-multisine", SHORT_IDENT)


@pytest.fixture(scope="session")
def tripped_rrd(recordings: Path) -> tuple[Path, dict]:
    """A run the oscillation interlock stops (gains doubled at 1 s), exit 2."""
    return record(recordings, "tripped", "position-cascade", ("duration_s=3.0",),
                  ("unstable_gains:value=2.0,at_s=1.0",), exit_code=2)
