"""`motionbench export`: every channel of a real recording, sample for sample, in CSV,
Parquet and .mat, read back with the readers a student uses (csv, pyarrow, scipy.io.loadmat)
and compared with the recording as rerun's chunk reader (runtime.telemetry.readback, a
path independent of the dataframe API the export uses) sees it."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy.io import loadmat

from runtime.export.units import unit_of
from runtime.export.writers import matlab_name
from runtime.telemetry.readback import Recording, read_recording
from tests.export.recordings import motionbench


@pytest.fixture(scope="module")
def recorded(velocity_rrd: Path) -> Recording:
    return read_recording(velocity_rrd)


def _export(rrd: Path, out: Path, *options: str) -> list[Path]:
    result = motionbench("export", rrd, "--out", out, *options)
    assert result.returncode == 0, result.stderr
    return [Path(line) for line in result.stdout.splitlines()]


def _assert_every_channel(recorded: Recording, columns: dict[str, np.ndarray], cycles: np.ndarray) -> None:
    assert set(recorded.signals) == set(columns) - {"cycle", "time_s"}
    for channel, values in recorded.signals.items():
        assert np.array_equal(recorded.signal_cycles[channel], cycles), channel
        assert np.array_equal(values, columns[channel], equal_nan=True), channel  # bit for bit, NaN in place
    assert np.array_equal(recorded.cycles, cycles)
    np.testing.assert_allclose(columns["time_s"], recorded.time_s, rtol=0, atol=1e-12)


def test_csv_round_trip_every_channel_with_units_in_the_header(velocity_rrd: Path, recorded: Recording,
                                                              tmp_path: Path) -> None:
    written = _export(velocity_rrd, tmp_path / "run.csv")
    assert [p.name for p in written] == ["run.csv", "run.events.csv", "run.meta.json"]
    with (tmp_path / "run.csv").open(encoding="utf-8") as handle:
        header = next(csv.reader(handle))
    assert "motor.velocity_rad_s [rad/s]" in header and "motor.torque_cmd_nm [N*m]" in header
    assert "timing.lateness_us [us]" in header and "safety.state [1]" in header
    data = np.loadtxt(tmp_path / "run.csv", delimiter=",", skiprows=1, ndmin=2)
    names = [h.rsplit(" [", 1)[0] for h in header]
    columns = {name: data[:, i] for i, name in enumerate(names)}
    _assert_every_channel(recorded, columns, columns["cycle"].astype(np.int64))


def test_csv_events_and_run_properties(velocity_rrd: Path, recorded: Recording, tmp_path: Path) -> None:
    _export(velocity_rrd, tmp_path / "run.csv")
    with (tmp_path / "run.events.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert [(int(r["cycle"]), r["level"], r["text"]) for r in rows] == recorded.events
    assert [r["kind"] for r in rows][0] == "start"
    meta = json.loads((tmp_path / "run.meta.json").read_text(encoding="utf-8"))
    assert meta["preset_yaml"] == recorded.properties["preset"]["yaml"]
    assert meta["rig_yaml"] == recorded.properties["rig"]["yaml"]
    assert meta["code_version"] == recorded.properties["code"]["version"]
    assert json.loads(meta["overrides"]) == {"duration_s": "1.0"}
    assert json.loads(meta["parameters"])["duration_s"] == 1.0
    assert meta["units"]["load.position_rad"] == "rad"


def test_parquet_round_trip_with_units_in_the_schema(velocity_rrd: Path, recorded: Recording, tmp_path: Path) -> None:
    written = _export(velocity_rrd, tmp_path / "run.parquet")
    assert [p.name for p in written] == ["run.parquet", "run.events.parquet"]
    table = pq.read_table(tmp_path / "run.parquet")
    columns = {name: table.column(name).to_numpy() for name in table.column_names}
    _assert_every_channel(recorded, columns, columns["cycle"])
    for fld in table.schema:
        assert fld.metadata[b"unit"].decode() == unit_of(fld.name), fld.name
    meta = json.loads(table.schema.metadata[b"motionbench"])
    assert meta["preset_yaml"] == recorded.properties["preset"]["yaml"]
    events = pq.read_table(tmp_path / "run.events.parquet").to_pydict()
    assert list(zip(events["cycle"], events["level"], events["text"], strict=True)) == recorded.events


def test_mat_round_trip_one_variable_per_channel(velocity_rrd: Path, recorded: Recording, tmp_path: Path) -> None:
    _export(velocity_rrd, tmp_path / "run.mat")
    mat = loadmat(tmp_path / "run.mat", squeeze_me=True, simplify_cells=True)
    names = mat["channels"]  # Matlab name -> channel
    columns = {names[var]: np.atleast_1d(mat[var]) for var in names}
    assert all(mat[matlab_name(ch)].dtype == np.float64 for ch in recorded.signals)
    _assert_every_channel(recorded, columns, columns["cycle"].astype(np.int64))
    assert mat["units"]["motor_velocity_rad_s"] == "rad/s" and mat["units"]["time_s"] == "s"
    events = mat["events"]
    assert list(zip(np.atleast_1d(events["cycle"]).astype(int), events["level"], events["text"], strict=True)) \
        == recorded.events
    assert mat["run"]["preset_yaml"] == recorded.properties["preset"]["yaml"]
    assert mat["run"]["code_commit"] == recorded.properties["code"]["commit"]


def test_channels_and_time_window_select(velocity_rrd: Path, recorded: Recording, tmp_path: Path) -> None:
    _export(velocity_rrd, tmp_path / "part.parquet", "--channels", "motor.*", "shaft.twist_rad",
            "--from", "0.2", "--to", "0.5")
    table = pq.read_table(tmp_path / "part.parquet")
    expected = ["cycle", "time_s", *[c for c in recorded.signals if c.startswith("motor.")], "shaft.twist_rad"]
    assert table.column_names == expected
    t = table.column("time_s").to_numpy()
    keep = (recorded.time_s >= 0.2) & (recorded.time_s <= 0.5)
    assert len(t) == int(np.sum(keep)) and t.min() >= 0.2 and t.max() <= 0.5
    assert np.array_equal(table.column("motor.velocity_rad_s").to_numpy(),
                          recorded.signals["motor.velocity_rad_s"][keep])
    assert pq.read_table(tmp_path / "part.events.parquet").num_rows == 0  # start at 0 s, stop at 1 s


def test_format_from_the_suffix_and_default_next_to_the_recording(velocity_rrd: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy.rrd"
    copy.write_bytes(velocity_rrd.read_bytes())
    result = motionbench("export", copy, "--to", "mat")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "copy.mat").is_file()


@pytest.mark.slow
def test_identification_results_export_as_their_own_table(ident_run: tuple[Path, dict], tmp_path: Path) -> None:
    rrd, summary = ident_run
    written = _export(rrd, tmp_path / "id.mat")
    assert written == [tmp_path / "id.mat"]
    mat = loadmat(tmp_path / "id.mat", squeeze_me=True, simplify_cells=True)
    frf = mat["frf"]
    frequencies = np.atleast_1d(frf["frequency_hz"])
    assert len(frequencies) == summary["identification"]["frequencies"]["count"]
    assert mat["units"]["frf"]["frf_motor_velocity_motor_torque_magnitude_db"] == "dB"
    assert np.all(np.isfinite(frf["frf_motor_velocity_motor_torque_magnitude_db"]))
    csv_written = _export(rrd, tmp_path / "id.csv")
    assert tmp_path / "id.frf.csv" in csv_written
    data = np.loadtxt(tmp_path / "id.frf.csv", delimiter=",", skiprows=1, ndmin=2)
    assert np.array_equal(data[:, 0], frequencies)
