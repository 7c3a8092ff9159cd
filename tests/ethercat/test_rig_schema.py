"""The EtherCAT rig section: both shipped rigs load, presets run unchanged on them, and a
bad section is refused naming the file, the field and what is allowed."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from runtime.backends import make_backend
from runtime.config.load import load_rig
from runtime.errors import ConfigError
from runtime.presets import load_preset

ROOT = Path(__file__).resolve().parents[2]
VIRTUAL = ROOT / "presets" / "rigs" / "ethercat-virtual.yaml"


@pytest.mark.parametrize("rig", ["ethercat-virtual", "ethercat-maxpos"])
@pytest.mark.parametrize("preset", ["velocity-pi", "position-cascade"])
def test_presets_run_unchanged_on_the_ethercat_rigs(preset: str, rig: str) -> None:
    experiment = load_preset(preset, rig)
    assert experiment.rig.backend == "ethercat" and experiment.rig.ethercat.vendor_id == 0xFB
    assert type(make_backend(experiment.rig)).__name__ == "EtherCatBackend"  # not opened: no bus needed


def _write(tmp_path: Path, change) -> Path:  # noqa: ANN001
    data = yaml.safe_load(VIRTUAL.read_text())
    change(data)
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(("change", "expected"), [
    (lambda d: d.pop("ethercat"), "backend 'ethercat' needs an 'ethercat' section"),
    (lambda d: d["ethercat"].update(interface="eth 0"), "ethercat.interface"),
    (lambda d: d["ethercat"]["load"].update(position=1), "share slave position 1"),
    (lambda d: d["ethercat"]["motor"].update(rated_torque_nm=0), "ethercat.motor.rated_torque_nm"),
    (lambda d: d["ethercat"].update(complete_access="yes"), "ethercat.complete_access"),
    (lambda d: d["ethercat"].update(wkc_trip_misses=0), "ethercat.wkc_trip_misses"),
    (lambda d: d.update(backend="canopen"), "backend"),
])
def test_bad_sections_are_refused_with_the_field(tmp_path: Path, change, expected: str) -> None:  # noqa: ANN001
    path = _write(tmp_path, change)
    with pytest.raises(ConfigError) as info:
        load_rig(path)
    text = "\n".join(info.value.problems)
    assert str(path) in text and expected in text, text
