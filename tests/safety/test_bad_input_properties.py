"""Bad input everywhere, property-based (hypothesis, 500 generated cases each).

Presets, rigs and `--set` values are mutated from the shipped, valid files: a leaf
replaced by NaN, an infinity, a huge or negative number, a value of the wrong type; an
unknown key added; a required key removed. Tuning commands go to a running loop with
any path and any value. Every case ends in a clean refusal (ConfigError naming the
file, or CommandRefused) or, where the mutation happens to be valid, in a valid
object; never a traceback, never a start or a change with a bad value; a valid rig also
simulates its first cycles.
"""

from __future__ import annotations

import atexit
import copy
import math
import shutil
import tempfile
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from runtime.backends.base import Sensors
from runtime.backends.sim import SimBackend
from runtime.config.load import LIVE_TUNABLE, load_rig, presets_dir
from runtime.errors import CommandRefused, ConfigError
from runtime.presets import load_preset
from safety_bench import Bench

CASES = settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
WORK = Path(tempfile.mkdtemp(prefix="mb-props-"))
atexit.register(shutil.rmtree, WORK, True)

RIG = yaml.safe_load((presets_dir() / "rigs" / "sim-paper.yaml").read_text())
PRESETS = {name: yaml.safe_load((presets_dir() / f"{name}.yaml").read_text())
           for name in ("velocity-pi", "position-cascade")}

# values no schema field accepts
ALWAYS_BAD = st.sampled_from([math.nan, math.inf, -math.inf, [1, 2], {"x": 1}, "0.1 N*m", [], {}])
# values some fields accept and others do not
MAYBE_BAD = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False), st.integers(min_value=-10**30, max_value=10**30),
    st.sampled_from([1e308, -1e308, 0.0, -0.0, -1.0, 1e-320, True, False, None, "", "sim", "x" * 300]),
)


def leaves(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Paths of every scalar in a parsed YAML document."""
    if isinstance(node, dict):
        return [p for key, value in node.items() for p in leaves(value, (*prefix, key))]
    if isinstance(node, list):
        return [p for i, value in enumerate(node) for p in leaves(value, (*prefix, i))]
    return [prefix]


def mappings(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Paths of every mapping (where an unknown key can be added)."""
    found = [prefix] if isinstance(node, dict) else []
    children = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, value in children:
        found += mappings(value, (*prefix, key))
    return found


def at(node: Any, path: tuple) -> Any:
    for part in path:
        node = node[part]
    return node


@st.composite
def mutated(draw: st.DrawFn, document: dict) -> tuple[dict, bool]:
    """A copy of `document` with one mutation; True when it can never be valid."""
    data = copy.deepcopy(document)
    how = draw(st.sampled_from(["always_bad", "maybe_bad", "unknown_key", "remove"]))
    if how in ("always_bad", "maybe_bad"):
        path = draw(st.sampled_from(leaves(data)))
        parent, original = at(data, path[:-1]), at(data, path)
        bad = ALWAYS_BAD.filter(lambda v: not isinstance(v, str)) if isinstance(original, str) else ALWAYS_BAD
        parent[path[-1]] = draw(bad if how == "always_bad" else MAYBE_BAD)
        return data, how == "always_bad"
    if how == "unknown_key":  # not in the free-named mappings (flywheels by name)
        path = draw(st.sampled_from([p for p in mappings(data) if not p or p[-1] != "flywheels_kg_m2"]))
        at(data, path)[draw(st.sampled_from(["colour", "kp_", "Torque_limit_nm", "__class__", "!!python"]))] = 1.0
        return data, True
    path = draw(st.sampled_from([p for p in mappings(data) if at(data, p)]))
    key = draw(st.sampled_from(sorted(at(data, path), key=str)))
    del at(data, path)[key]
    return data, False  # some keys have defaults


def assert_clean(exc: ConfigError, source: Path) -> None:
    assert exc.problems and all(line.startswith(str(source)) for line in exc.problems), exc.problems


def finite_everywhere(model: Any) -> bool:
    numbers = [v for p in leaves(model.model_dump()) if isinstance(v := at(model.model_dump(), p), float)]
    return all(math.isfinite(v) for v in numbers)


@CASES
@given(st.sampled_from(sorted(PRESETS)).flatmap(lambda name: st.tuples(st.just(name), mutated(PRESETS[name]))))
def test_mutated_presets_are_refused_cleanly_or_valid(case: tuple[str, tuple[dict, bool]]) -> None:
    name, (data, never_valid) = case
    path = WORK / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, allow_unicode=True))
    try:
        exp = load_preset(path, presets_dir() / "rigs" / "sim-paper.yaml")
    except ConfigError as exc:
        assert_clean(exc, path)
        return
    assert not never_valid, f"accepted an impossible preset: {data}"
    assert finite_everywhere(exp.preset)


@CASES
@given(mutated(RIG))
@example(({**RIG, "plant": {**RIG["plant"], "motor_inertia_kg_m2": 5e-324}}, False))
@example(({**RIG, "plant": {**RIG["plant"], "current_loop_lag_s": 5e-324}}, False))
@example(({**RIG, "sim": {"coulomb_friction": {"motor_nm": 5e-324, "load_nm": 0.01}}}, False))
def test_mutated_rigs_are_refused_cleanly_or_valid(case: tuple[dict, bool]) -> None:
    data, never_valid = case
    path = WORK / "rig.yaml"
    path.write_text(yaml.safe_dump(data, allow_unicode=True))
    try:
        rig, _, _ = load_rig(path)
    except ConfigError as exc:
        assert_clean(exc, path)
        return
    assert not never_valid, f"accepted an impossible rig: {data}"
    assert finite_everywhere(rig)
    assert_simulates(rig)


def assert_simulates(rig: Any) -> None:
    """A rig that passes check also runs: its simulator compiles and its first cycles are
    finite (a denormal inertia once passed check and crashed cycle 0 with NameError 'nan')."""
    backend = SimBackend(rig)
    backend.open()
    backend.enable()
    sensors = Sensors()
    for _ in range(3):
        backend.write(0.01, 0.0)
        backend.read(sensors)
    backend.close()
    assert math.isfinite(sensors.motor_velocity_rad_s) and math.isfinite(sensors.load_velocity_rad_s)


SET_PATHS = st.sampled_from(sorted({".".join(map(str, p)) for p in leaves(PRESETS["position-cascade"])}
                                   | {"controller.velocity.nope", "safety.twist_limit_rad", "x.y.z", ".", "a..b"}))
SET_TEXT = st.one_of(st.sampled_from([".nan", ".inf", "-.inf", "1e999", "-1", "0", "[1, 2]", "{a: 1}", "yes",
                                      "~", "!!python/object:os.system ls", "'0.1'", "0x10", "1_000"]),
                     st.floats().map(repr), st.text(max_size=12))


@CASES
@given(SET_PATHS, SET_TEXT)
@example("rig", "/0")  # found by a random run: the no-such-rig line did not say who named it
@example("rig", "/")
def test_set_overrides_are_refused_cleanly_or_valid(path: str, text: str) -> None:
    try:
        exp = load_preset("position-cascade", None, (f"{path}={text}",))
    except ConfigError as exc:
        # each line names where the problem is: the preset (with --set), the --set itself, or the rig it named
        assert exc.problems and all("--set" in line or ".yaml" in line for line in exc.problems), exc.problems
        return
    assert finite_everywhere(exp.preset)


@pytest.fixture(scope="module")
def running_bench(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    exp = load_preset("position-cascade")
    bench = Bench(exp)
    bench.start()
    bench.step(10)
    yield bench
    bench.close()


TUNE_PATHS = st.one_of(st.sampled_from(sorted(LIVE_TUNABLE | {"controller.velocity.kd", "duration_s", "", "kp",
                                                              "controller.velocity.kp.x", "controller..kp"})),
                       st.text(max_size=30))
TUNE_VALUES = st.one_of(st.floats(), st.integers(min_value=-10**40, max_value=10**40), st.booleans(), st.none(),
                        st.text(max_size=5), st.lists(st.floats(), max_size=2))


@CASES
@given(TUNE_PATHS, TUNE_VALUES)
def test_tuning_commands_change_nothing_unless_valid(running_bench: Bench, path: str, value: Any) -> None:
    bench = running_bench
    chain = bench.loop.chain
    before = (chain.velocity_law.kp, chain.velocity_law.ki, chain.velocity_law.kd, chain.controller.position_kp
              if hasattr(chain.controller, "position_kp") else None)
    bounds = chain.preset.tunable.get(path)
    try:
        result = bench.command("set", path, value)
    except CommandRefused as exc:
        assert str(exc)
        after = (chain.velocity_law.kp, chain.velocity_law.ki, chain.velocity_law.kd, chain.controller.position_kp
                 if hasattr(chain.controller, "position_kp") else None)
        assert after == before  # nothing changed
        return
    # accepted: a tunable path, a real finite number within its bounds
    assert bounds is not None and not isinstance(value, bool) and isinstance(value, (int, float))
    assert math.isfinite(value) and bounds.min <= value <= bounds.max
    assert result["value"] == float(value)
    bench.step(1)
    assert bench.supervisor.state == 1  # the running experiment took it in its stride


def test_tuning_the_position_gain_to_the_loops_limit_is_refused_and_changes_nothing() -> None:
    # bounds as wide as the load-time rule allows would let 2000 1/s through; the set command
    # refuses at 2 / period_s (runtime.config.sampling_rules) before it looks at the bounds
    exp = load_preset("position-cascade")
    bench = Bench(exp)
    try:
        bench.start()
        bench.step(5)
        chain = bench.loop.chain
        before = chain.controller.position_kp
        with pytest.raises(CommandRefused, match=r"controller.position.kp=2500.0 refused: at or above 2 / period_s "
                                                 r"= 2000 1/s, .*\(allowed: below 2000 1/s\)"):
            bench.command("set", "controller.position.kp", 2500.0)
        bench.step(1)
        assert chain.controller.position_kp == before
        assert not [e for e in bench.events if e.kind == "parameter"]
        assert bench.command("set", "controller.position.kp", 30.0)["value"] == 30.0
    finally:
        bench.close()
