"""The rig option `realtime.spin_us`: sleep to the deadline minus it, then spin.

Only what holds on any machine is asserted: the wait never ends before its deadline,
and the option is validated with the file and field named; how late the loop wakes is
benchmarks/bench_runtime.py's table, never a test."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from runtime.config.load import load_rig, presets_dir
from runtime.errors import ConfigError
from runtime.loop.realtime import now_ns, sleep_until


@pytest.mark.parametrize("spin_us", [0.0, 50.0, 200.0])
def test_the_wait_never_ends_before_its_deadline(spin_us: float) -> None:
    deadline = now_ns() + 300_000
    for _ in range(20):
        sleep_until(deadline, round(spin_us * 1000))
        assert now_ns() >= deadline
        deadline += 300_000


def test_the_shipped_rigs_do_not_spin() -> None:
    for name in ("sim-paper", "ethercat-maxpos"):
        assert load_rig(name)[0].realtime.spin_us == 0.0


def rig_file(tmp_path: Path, spin_us: object) -> Path:
    data = yaml.safe_load((presets_dir() / "rigs" / "sim-paper.yaml").read_text())
    data["realtime"] = {"spin_us": spin_us}
    path = tmp_path / "spin.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_spin_is_read_from_the_rig(tmp_path: Path) -> None:
    assert load_rig(rig_file(tmp_path, 150.0))[0].realtime.spin_us == 150.0


@pytest.mark.parametrize("spin_us, words", [(500.0, "half of period_s"), (-1.0, "greater than or equal to 0"),
                                            ("fast", "number")])
def test_a_bad_spin_is_refused_naming_the_file_and_field(tmp_path: Path, spin_us: object, words: str) -> None:
    with pytest.raises(ConfigError) as refused:
        load_rig(rig_file(tmp_path, spin_us))
    text = str(refused.value)
    assert "spin.yaml" in text and "realtime" in text and words in text
