"""Bad inputs to export, report and compare: one clear line on stderr, exit 2, no traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.export.recordings import motionbench


@pytest.fixture(scope="module")
def bad_files(velocity_rrd: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, str]]:
    """name -> (file, what its message must say)."""
    folder = tmp_path_factory.mktemp("bad")
    data = velocity_rrd.read_bytes()
    truncated = folder / "truncated.rrd"
    truncated.write_bytes(data[: len(data) // 2])  # a run's file cut in the middle of a message
    foreign = folder / "notes.rrd"
    foreign.write_text("kp = 0.05\n", encoding="utf-8")
    empty = folder / "empty.rrd"
    empty.write_bytes(b"")
    other = folder / "other.rrd"  # a real rerun recording, of something else
    import rerun as rr

    rec = rr.RecordingStream("someone-else", make_default=False, make_thread_default=False)
    rec.save(str(other))
    rec.set_time("frame", sequence=0)
    rec.log("points", rr.Scalars(1.0))
    rec.flush()
    rec.disconnect()
    return {
        "other": (other, "not of a motionbench run"),
        "missing": (folder / "missing.rrd", "no such file"),
        "truncated": (truncated, "truncated or damaged"),
        "foreign": (foreign, "not a rerun recording"),
        "empty": (empty, "not a rerun recording"),
        "folder": (folder, "a folder"),
    }


def _assert_one_line(result, path: Path, says: str) -> None:
    assert result.returncode == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert str(path) in lines[0] and says in lines[0], lines[0]
    assert "Traceback" not in result.stderr


@pytest.mark.parametrize("case", ["missing", "truncated", "foreign", "empty", "folder", "other"])
def test_export_refuses_a_bad_recording(case: str, bad_files: dict[str, tuple[Path, str]], tmp_path: Path) -> None:
    path, says = bad_files[case]
    result = motionbench("export", path, "--out", tmp_path / "x.csv")
    _assert_one_line(result, path, says)
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("case", ["truncated", "foreign"])
def test_report_and_compare_refuse_a_bad_recording(case: str, bad_files: dict[str, tuple[Path, str]],
                                                    velocity_rrd: Path, tmp_path: Path) -> None:
    path, says = bad_files[case]
    _assert_one_line(motionbench("report", velocity_rrd, path, "--out", tmp_path / "r.html"), path, says)
    assert not (tmp_path / "r.html").exists()
    _assert_one_line(motionbench("compare", velocity_rrd, path, "--save", tmp_path / "c.rrd", "--no-viewer"),
                     path, says)


@pytest.mark.parametrize(("options", "says"), [
    (("--channels", "nothing.*"), "no channel matches nothing.*"),
    (("--to", "xlsx"), "--to xlsx: unknown format"),
    (("--from", "0.8", "--to", "0.2"), "the window ends before it starts"),
    (("--from", "5", "--to", "6"), "no sample between 5.0 s and 6.0 s"),
    (("--to", "csv", "--to", "mat"), "give one format and at most one end time"),
])
def test_export_refuses_bad_options_in_one_line(options: tuple[str, ...], says: str, velocity_rrd: Path,
                                                tmp_path: Path) -> None:
    result = motionbench("export", velocity_rrd, "--out", tmp_path / "x.csv", *options)
    assert result.returncode == 2, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and says in result.stderr, result.stderr
