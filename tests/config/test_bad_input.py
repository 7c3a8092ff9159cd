"""Bad input found by fuzzing (issue 18): each case refused with the file and the field,
never a traceback, a hang, or a value read differently from what was written.

A case that hung on the old code (a FIFO) runs in a thread with a bound; the FIFO's
write end is opened afterwards, so that a reader still blocked in open() is released.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any, Callable

import pytest
import yaml

from runtime.backends.base import Sensors
from runtime.backends.sim import SimBackend
from runtime.backends.sim_plant import TwoMassPlant
from runtime.config.load import list_presets, load_rig, parse_assignment, presets_dir, read_experiment
from runtime.config.schema import PlantParams, Rig
from runtime.errors import BackendError, ConfigError
from runtime.presets import load_preset

RIG = yaml.safe_load((presets_dir() / "rigs" / "sim-paper.yaml").read_text())
PRESET_TEXT = (presets_dir() / "velocity-pi.yaml").read_text()


def write_rig(tmp_path: Path, section: str, field: str, value: Any) -> Path:
    data = yaml.safe_load(yaml.safe_dump(RIG))
    data.setdefault(section, {})
    data[section][field] = value
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


# -------------------------------------------------------------- values that crashed the loop

@pytest.mark.parametrize(("section", "field", "allowed"), [
    ("plant", "motor_inertia_kg_m2", "[1e-07, 1] kg*m^2"),
    ("plant", "load_inertia_kg_m2", "[1e-07, 1] kg*m^2"),
    ("plant", "current_loop_lag_s", "0 (off) or [1e-06, 0.1] s"),
    ("plant", "shaft_stiffness_nm_per_rad", "[0.001, 1e+06] N*m/rad"),
])
def test_a_denormal_plant_field_is_refused_with_its_physical_range(tmp_path: Path, section: str, field: str,
                                                                  allowed: str) -> None:
    path = write_rig(tmp_path, section, field, 5e-324)  # passed check, then NameError 'nan' at cycle 0
    with pytest.raises(ConfigError) as caught:
        load_rig(path)
    (line,) = caught.value.problems
    assert line.startswith(str(path)) and field in line and f"allowed: {allowed}" in line, line


def test_the_generated_simulator_code_never_holds_a_non_finite_literal() -> None:
    from runtime.backends.sim_plant import literal  # here: the old code had none (for its run of this file)

    with pytest.raises(BackendError, match="not finite|inf"):
        literal(float("inf"))
    assert float(literal(0.1)) == 0.1 and literal(-2.5e-300) == "-2.5e-300"
    # a plant the schema refuses, built around it: refused at construction, not a NameError per cycle
    plant = PlantParams.model_construct(**{**PlantParams.model_validate(RIG["plant"]).__dict__,
                                           "motor_inertia_kg_m2": 5e-324})
    with pytest.raises(BackendError, match="finite"):
        TwoMassPlant(plant, 0.001)


def test_every_corner_of_the_plant_ranges_simulates_finitely() -> None:
    corners = [(1e-7, 1e-7, 1e6, 0.0, 1e-6), (1.0, 1.0, 1e-3, 1e3, 0.1), (1e-7, 1.0, 1e6, 1e3, 0.0)]
    for im, il, k, d, lag in corners:
        data = {**RIG, "plant": {**RIG["plant"], "motor_inertia_kg_m2": im, "load_inertia_kg_m2": il,
                                 "shaft_stiffness_nm_per_rad": k, "shaft_damping_nm_s_per_rad": d,
                                 "current_loop_lag_s": lag},
                "sim": {"coulomb_friction": {"motor_nm": 10.0, "load_nm": 10.0}}}
        backend = SimBackend(Rig.model_validate(data))
        backend.open()
        backend.enable()
        sensors = Sensors()
        for _ in range(100):
            backend.write(0.5, 0.0)
            backend.read(sensors)
        assert all(abs(v) < 1e300 for v in (sensors.motor_velocity_rad_s, sensors.load_position_rad))
        backend.close()


# -------------------------------------------------------------- YAML that gave a traceback

def preset_file(tmp_path: Path, extra: str, name: str = "p.yaml") -> Path:
    path = tmp_path / name
    path.write_text(PRESET_TEXT + extra)
    return path


def refusal(call: Callable[[], Any]) -> list[str]:
    with pytest.raises(ConfigError) as caught:
        call()
    return caught.value.problems


@pytest.mark.parametrize(("opener", "closer"), [("[", "]"), ("{a: ", "}"), ("- ", "")],
                         ids=["flow-list", "flow-mapping", "block-list"])
def test_deeply_nested_yaml_is_refused_not_a_recursion_error(tmp_path: Path, opener: str, closer: str) -> None:
    # flow nesting also cost the scanner the square of its depth: 20000 levels, seconds
    path = preset_file(tmp_path, "notes:\n  " + opener * 20000 + "1" + closer * 20000 + "\n")
    (line,) = refusal(lambda: read_experiment(path))
    assert line.startswith(str(path)) and "nested more than 32 levels" in line


def test_a_5000_digit_integer_is_refused_with_its_field(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(PRESET_TEXT.replace("duration_s: ", "duration_s: " + "9" * 5000 + " #", 1))
    (line,) = refusal(lambda: read_experiment(path))
    assert line.startswith(str(path)) and "duration_s: an integer of 5000 digits refused" in line


def test_a_set_index_of_a_unicode_digit_is_refused() -> None:
    (line,) = refusal(lambda: parse_assignment("reference.items.\u00b2.at_s=1"))  # '²'.isdigit() is True
    assert line.startswith("--set") and "'\u00b2' is not a field name or a list index" in line


def test_a_control_character_in_a_set_value_is_refused_in_one_line() -> None:
    (line,) = refusal(lambda: parse_assignment("description=\x08"))  # a traceback in the fuzzer
    assert line.startswith("--set description: not valid YAML: unacceptable character #x0008") and "\n" not in line


def test_a_duplicate_key_is_refused_with_both_lines(tmp_path: Path) -> None:
    path = preset_file(tmp_path, "duration_s: 99\n")
    (line,) = refusal(lambda: read_experiment(path))
    assert line.startswith(str(path)) and "duration_s: given twice (first on line" in line


@pytest.mark.parametrize("text", ["010", "0b11", "1:30", "1_000", "0o10"])
def test_yaml_1_1_numbers_are_refused_in_files_and_in_set(tmp_path: Path, text: str) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(PRESET_TEXT.replace("duration_s: ", f"duration_s: {text} #", 1))
    (line,) = refusal(lambda: read_experiment(path))
    assert line.startswith(str(path)) and "duration_s" in line and "YAML 1.1 and YAML 1.2" in line
    (line,) = refusal(lambda: parse_assignment(f"duration_s={text}"))
    assert line.startswith("--set duration_s") and "refused" in line


def test_hexadecimal_is_refused_in_set_but_read_in_files_for_ethercat_ids() -> None:
    (line,) = refusal(lambda: parse_assignment("duration_s=0x10"))  # was 16 s
    assert line == "--set duration_s: '0x10' is hexadecimal; allowed here: decimal numbers only, e.g. 16"
    rig, _, _ = load_rig("ethercat-virtual")
    assert rig.ethercat.vendor_id == 0xFB and rig.ethercat.motor.product_code == 0x61500000


def test_yaml_1_1_booleans_stay_text_and_a_boolean_field_refuses_them(tmp_path: Path) -> None:
    data = yaml.safe_load(yaml.safe_dump(RIG))
    data["sim"] = {"torque_saturation": True}
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump(data).replace("torque_saturation: true", "torque_saturation: yes"))
    (line,) = refusal(lambda: load_rig(path))
    assert "sim.torque_saturation" in line and "'yes'" in line


def test_aliases_that_expand_to_millions_of_values_are_refused(tmp_path: Path) -> None:
    lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"a{n}: &a{n} [{', '.join([f'*a{n - 1}'] * 10)}]" for n in range(1, 9)]  # 10**9 values
    path = preset_file(tmp_path, "\n".join(lines) + "\n")
    (line,) = refusal(lambda: read_experiment(path))
    assert line.startswith(str(path)) and "aliases (*name) expand to" in line and "at most 100000" in line


def test_a_few_aliases_as_yaml_safe_dump_writes_them_are_read(tmp_path: Path) -> None:
    item = {"at_s": 1.0, "value": 2.0}
    assert parse_yaml_text(yaml.safe_dump({"items": [item, item]})) == {"items": [item, item]}


def parse_yaml_text(text: str) -> Any:
    from runtime.config.load import parse_yaml

    return parse_yaml(text, "x.yaml")


def test_a_10_mb_field_is_refused_by_size_without_repeating_it(tmp_path: Path) -> None:
    path = preset_file(tmp_path, "description2: " + "x" * 10_000_000 + "\n")
    (line,) = refusal(lambda: read_experiment(path))
    assert line.startswith(str(path)) and "allowed: at most 262144 bytes" in line and len(line) < 300
    (line,) = refusal(lambda: parse_assignment("description=" + "x" * 10_000_000))
    assert "allowed: at most 1024" in line and len(line) < 300


def test_a_long_wrong_value_is_shown_shortened(tmp_path: Path) -> None:
    (line,) = refusal(lambda: load_preset("velocity-pi", None, ("duration_s=" + "y" * 900,)))
    assert "duration_s" in line and "(900 characters)" in line and len(line) < 300


# -------------------------------------------------------------- files that hung

def bounded(call: Callable[[], Any], fifo: Path, timeout_s: float = 20.0) -> BaseException | None:
    """Run `call` in a thread; release a reader blocked on `fifo` if it did not finish."""
    outcome: list[BaseException | None] = []

    def target() -> None:
        try:
            call()
            outcome.append(None)
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            outcome.append(exc)

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(timeout_s)
    if thread.is_alive():  # blocked in open(): give it a writer, so the thread ends
        fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
        os.close(fd)
        thread.join(timeout_s)
        pytest.fail(f"{fifo}: reading it blocked (a FIFO must be refused without opening it)")
    return outcome[0]


def test_a_fifo_as_preset_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    error = bounded(lambda: load_preset(fifo), fifo)
    assert isinstance(error, ConfigError), error
    assert error.problems == [f"{fifo}: a FIFO (named pipe), not a regular file; allowed: a YAML file"]


def test_a_fifo_as_rig_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "rig.yaml"
    os.mkfifo(fifo)
    error = bounded(lambda: load_preset("velocity-pi", fifo), fifo)
    assert isinstance(error, ConfigError) and "a FIFO (named pipe), not a regular file" in error.problems[0]


# -------------------------------------------------------------- one bad file in the folder

@pytest.fixture
def folder_with_bad_files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = tmp_path / "presets"
    (folder / "rigs").mkdir(parents=True)
    for rig in (presets_dir() / "rigs").glob("*.yaml"):
        (folder / "rigs" / rig.name).write_text(rig.read_text())
    (folder / "velocity-pi.yaml").write_text(PRESET_TEXT)
    (folder / "deep.yaml").write_text("a: " + "[" * 3000 + "]" * 3000 + "\n")
    (folder / "huge-int.yaml").write_text("name: " + "7" * 5000 + "\n")
    os.mkfifo(folder / "pipe.yaml")
    monkeypatch.setenv("MOTIONBENCH_PRESETS", str(folder))
    return folder


def test_one_bad_file_does_not_hide_the_good_presets(folder_with_bad_files: Path) -> None:
    found = {path.stem: description for path, _, description in list_presets()}
    assert set(found) == {"velocity-pi", "deep", "huge-int", "pipe"}
    assert not found["velocity-pi"].startswith("INVALID")
    assert "nested more than 32 levels" in found["deep"]
    assert "5000 digits" in found["huge-int"]
    assert "FIFO" in found["pipe"]


def test_the_presets_command_lists_a_bad_file_as_its_error(folder_with_bad_files: Path) -> None:
    result = subprocess.run([sys.executable, "-m", "runtime.cli", "presets"], capture_output=True, text=True,
                            timeout=120, env={**os.environ, "MOTIONBENCH_PRESETS": str(folder_with_bad_files)})
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr and "velocity-pi" in result.stdout
    assert "INVALID" in result.stdout and "nested more than 32 levels" in result.stdout


def test_the_consoles_browser_shows_a_bad_file_as_its_error(folder_with_bad_files: Path) -> None:
    from console.views.presets import read_presets

    entries = {entry.path.stem: entry for entry in read_presets(folder_with_bad_files)}
    assert entries["velocity-pi"].valid and not entries["deep"].valid and not entries["pipe"].valid
    assert "FIFO" in entries["pipe"].problems[0]
