"""The simulator's higher bending modes (`sim.bending_modes`, runtime.config.bending).

References are built here: the chain of masses is assembled from its mass, stiffness and
damping matrices, discretised by `zoh_frf` of test_sim (the modified z-transform written
out there), and the resonance is read off the simulator's measured frequency response by
a local fit, not taken from the simulator's code.
"""

from __future__ import annotations

import math
from pathlib import Path

import control as ct
import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose, assert_array_equal

from runtime.backends.sim import SimBackend, describe_options
from runtime.backends.sim_plant import TwoMassPlant
from runtime.design.discretisation import continuous_model
from runtime.config.bending import branch_shafts
from runtime.config.load import load_rig
from runtime.config.schema import BendingMode, Rig, SimOptions
from runtime.errors import BackendError, ConfigError
from runtime.ident.models import two_mass_response
from tests.backends.test_sim import PRESETS, load_inertia, make_rig, physical_ss, rig_data, run, started, zoh_frf

MODE = {"side": "motor", "frequency_rad_s": 2000.0, "damping_ratio": 0.015, "inertia_share": 0.05}
TWO_MODES = [{"side": "load", "frequency_rad_s": 1500.0, "damping_ratio": 0.02, "inertia_share": 0.04},
             {"side": "motor", "frequency_rad_s": 2600.0, "damping_ratio": 0.01, "inertia_share": 0.1}]
BELOW_SHARE = 1 / 3  # "unchanged below a third of the mode frequency" ...
BELOW_TOLERANCE = 0.03  # ... to 3 % of the complex response: the mode's mass, no longer quite
# rigid there, shifts the lightly damped two-mass resonance (xi 0.02) by 0.05 %; 1.8 % for MODE


def chain_ss(rig: Rig) -> ct.StateSpace:
    """Motor, load and mode masses from M, C, K; inputs (u_m, u_l), outputs (w_m, w_l)."""
    p, shafts = rig.plant, branch_shafts(rig.plant, rig.sim.bending_modes)
    n, node = 2 + len(shafts), {"motor": 0, "load": 1}
    split = [sum(s.inertia_kg_m2 for s in shafts if s.side == side) for side in ("motor", "load")]
    m = np.diag([p.motor_inertia_kg_m2 - split[0], load_inertia(rig) - split[1]] + [s.inertia_kg_m2 for s in shafts])
    k, c = np.zeros((n, n)), np.diag([p.motor_viscous_friction_nm_s_per_rad, p.load_viscous_friction_nm_s_per_rad]
                                     + [0.0] * len(shafts))
    links = [(0, 1, p.shaft_stiffness_nm_per_rad, p.shaft_damping_nm_s_per_rad)]
    links += [(node[s.side], 2 + j, s.stiffness_nm_per_rad, s.damping_nm_s_per_rad) for j, s in enumerate(shafts)]
    for a, b, stiffness, damping in links:
        for matrix, value in ((k, stiffness), (c, damping)):
            matrix[np.ix_([a, b], [a, b])] += value * np.array([[1.0, -1.0], [-1.0, 1.0]])
    lag = p.current_loop_lag_s
    a = np.zeros((2 * n + 2, 2 * n + 2))
    a[:n, n:2 * n] = np.eye(n)
    a[n:2 * n, :n], a[n:2 * n, n:2 * n] = -np.linalg.solve(m, k), -np.linalg.solve(m, c)
    a[n:n + 2, 2 * n:] = np.diag(1.0 / np.diag(m)[:2])  # the drives' torques on motor and load
    a[2 * n:, 2 * n:] = -np.eye(2) / lag
    b = np.zeros((2 * n + 2, 2))
    b[2 * n:, :] = np.eye(2) / lag
    out = np.zeros((2, 2 * n + 2))
    out[0, n], out[1, n + 1] = 1.0, 1.0
    return ct.ss(a, b, out, np.zeros((2, 2)))


def measured_frf(rig: Rig) -> tuple[np.ndarray, np.ndarray]:
    """(w, motor torque -> motor velocity) of the simulator: a multisine over 1 rad/s to
    2.7 kHz with lines every 10 rad/s around 2000 rad/s; the last of 4 periods."""
    period_s, n = rig.period_s, 6284  # bin spacing 2*pi / (n*T) = 1 rad/s
    bins = np.unique(np.r_[np.round(np.geomspace(1, 2700, 40)), np.arange(1300, 2800, 10)].astype(int))
    k = np.arange(n)
    schroeder = -np.pi * bins * (bins - 1) / len(bins)
    u = 0.002 * np.cos(2 * np.pi * np.outer(k, bins) / n + schroeder).sum(axis=1)
    y = run(started(rig), np.tile(u, 4))["motor_velocity_rad_s"][-n:]
    return bins * 2 * np.pi / (n * period_s), np.fft.fft(y)[bins] / np.fft.fft(u)[bins]


def local_resonance(w_rad_s: np.ndarray, g: np.ndarray, period_s: float, near_rad_s: float) -> tuple[float, float]:
    """(frequency, damping) of the pole of a sampled response within 5 % of `near_rad_s`.

    Locally g(z) = N(z) / (z - p) with a complex pole p and a cubic N (the rest of the plant,
    smooth there, and the nearby antiresonance go into N): linear least squares, reweighted by
    1 / |z - p| (Sanathanan-Koerner) to undo Levy's bias. As the sampled plant's poles are
    exactly e^{s T}, p gives the continuous pole s = log(p) / T."""
    band = np.abs(w_rad_s / near_rad_s - 1.0) < 0.05
    z, gb = np.exp(1j * w_rad_s[band] * period_s), g[band]
    weight = np.ones(len(z))
    for _ in range(5):
        lhs = np.column_stack([gb, z**3, z**2, z, np.ones_like(z)]) / weight[:, None]
        pole_z = np.linalg.lstsq(lhs, gb * z / weight, rcond=None)[0][0]
        weight = np.abs(z - pole_z)
    pole = np.log(pole_z) / period_s
    return float(abs(pole)), float(-pole.real / abs(pole))


@pytest.fixture(scope="module")
def bending() -> tuple[Rig, np.ndarray, np.ndarray]:
    rig = make_rig(sim={"bending_modes": [MODE]})
    return (rig, *measured_frf(rig))


# -------------------------------------------------------------- the response


def test_reference_chain_has_its_poles_at_the_modes():
    """What the parameters mean: the chain assembled here from k_j, b_j has a pole pair at
    each configured frequency and damping ratio, the two-mass resonance next to them."""
    for modes in ([MODE], TWO_MODES):
        rig = make_rig(sim={"bending_modes": modes})
        poles = np.linalg.eigvals(np.asarray(chain_ss(rig).A))
        for mode in modes:
            pole = poles[np.argmin(np.abs(np.abs(poles) - mode["frequency_rad_s"]))]
            assert abs(pole) == pytest.approx(mode["frequency_rad_s"], rel=1e-9)
            assert -pole.real / abs(pole) == pytest.approx(mode["damping_ratio"], rel=1e-6)


OTHER_MODE = {"side": "motor", "frequency_rad_s": 1500.0, "damping_ratio": 0.03, "inertia_share": 0.15}


@pytest.mark.parametrize("mode", [MODE, OTHER_MODE], ids=["2000rad_s", "1500rad_s"])
def test_frf_shows_the_mode_at_its_frequency_and_damping(bending, mode):
    """Motor torque command -> motor velocity, measured on the simulator: 2 % and 20 %."""
    rig, w, g = bending if mode is MODE else (make_rig(sim={"bending_modes": [mode]}), None, None)
    if g is None:
        w, g = measured_frf(rig)
    frequency, damping = local_resonance(w, g, rig.period_s, mode["frequency_rad_s"])
    assert frequency == pytest.approx(mode["frequency_rad_s"], rel=0.02)
    assert damping == pytest.approx(mode["damping_ratio"], rel=0.2)


def test_frf_matches_the_zoh_of_the_chain(bending):
    """Within 1 % and 1 degree on every line, as model (7)'s FRF test in test_sim, and so
    does the identification's true model (runtime.ident.models) with the rig's modes."""
    rig, w, g = bending
    expected = zoh_frf(chain_ss(rig)[0, 0], rig.plant.network_delay_s, rig.period_s, w)
    assert_allclose(np.abs(g) / np.abs(expected), 1.0, rtol=0, atol=0.01)
    assert_allclose(np.degrees(np.angle(g / expected)), 0.0, rtol=0, atol=1.0)
    true = two_mass_response(rig.plant, rig.period_s, w, rig.sim.bending_modes)[:, 0, 0]
    assert_allclose(true, expected, rtol=1e-6)


def test_below_a_third_of_the_mode_the_response_is_the_two_mass_one(bending):
    rig, w, g = bending
    two_mass = zoh_frf(physical_ss(rig)[0, 0], rig.plant.network_delay_s, rig.period_s, w)
    deviation = np.abs(g / two_mass - 1.0)
    below = w < BELOW_SHARE * MODE["frequency_rad_s"]
    assert below.sum() >= 25
    assert deviation[below].max() < BELOW_TOLERANCE
    near = np.abs(w / MODE["frequency_rad_s"] - 1.0) < 0.01
    assert deviation[near].min() > 0.5  # and there the mode is plainly visible


def test_the_simulators_model_is_the_chain_for_modes_on_both_sides():
    """A load-side and a motor-side mode: all four entries of the 2x2 response are the
    reference chain's, and the exact step's poles e^{s T} sit at the configured modes."""
    rig = make_rig(sim={"bending_modes": TWO_MODES})
    w = np.geomspace(1.0, 3000.0, 300)
    model, chain = two_mass_response(rig.plant, rig.period_s, w, rig.sim.bending_modes), chain_ss(rig)
    for row in (0, 1):
        for col in (0, 1):
            expected = zoh_frf(chain[row, col], rig.plant.network_delay_s, rig.period_s, w)
            assert_allclose(model[:, row, col], expected, rtol=1e-7, err_msg=f"entry {row}{col}")
    phi = TwoMassPlant(rig.plant, rig.period_s, rig.sim.bending_modes).model.phi
    poles = np.log(np.linalg.eigvals(phi).astype(complex)) / rig.period_s
    for mode in TWO_MODES:
        pole = poles[np.argmin(np.abs(poles - mode["frequency_rad_s"] * complex(-mode["damping_ratio"], 1.0)))]
        assert abs(pole) == pytest.approx(mode["frequency_rad_s"], rel=1e-9)
        assert -pole.real / abs(pole) == pytest.approx(mode["damping_ratio"], rel=1e-6)


def test_compiled_step_with_modes_equals_matrix_step():
    """The generated code with two modes is x' = Phi x + G u, the modes' states included."""
    rig = make_rig(plant={"network_delay_s": 1.75e-3}, sim={"bending_modes": TWO_MODES})
    plant = TwoMassPlant(rig.plant, rig.period_s, rig.sim.bending_modes)
    m, rng = plant.model, np.random.default_rng(2)
    assert m.states[-4:] == ("tb0", "wb0", "tb1", "wb1")
    names = {"pm": "motor_position_rad", "pl": "load_position_rad", "wm": "motor_velocity_rad_s",
             "wl": "load_velocity_rad_s", "tm": "motor_torque_nm", "tl": "load_torque_nm"}
    x, commands = np.zeros(len(m.states)), [np.zeros(2)] * (m.whole_delay_periods + 2)
    for _ in range(60):
        u, extra = rng.normal(size=2), rng.normal(size=2) * (rng.random() < 0.5)
        plant.step(u[0], u[1], extra[0], extra[1])
        commands = [u] + commands[:-1]
        new, old = commands[m.whole_delay_periods], commands[m.whole_delay_periods + 1]
        x = m.phi @ x + m.gamma_old @ old + m.gamma_new @ new + m.gamma_extra @ extra
        x[m.states.index("th")] = x[0] - x[1]
        state = [getattr(plant, names[s]) for s in m.states[:7] if s != "th"] + plant.bending_state
        assert_allclose(state, [v for s, v in zip(m.states, x) if s != "th"], rtol=1e-12, atol=1e-12)
    plant.reset()
    assert plant.bending_state == [0.0] * 4


def test_rigid_body_and_dc_are_those_of_the_whole_inertia():
    """The modes only split the load: after 25 s of constant torque both sides turn at
    tau / (c_m + c_l), and the modes' shafts carry no twist (their masses have no friction)."""
    rig = make_rig(sim={"bending_modes": TWO_MODES})
    p, tau_nm = rig.plant, 0.03
    backend = started(rig)
    r = run(backend, np.full(25000, tau_nm))
    w_expected = tau_nm / (p.motor_viscous_friction_nm_s_per_rad + p.load_viscous_friction_nm_s_per_rad)
    assert_allclose([r["motor_velocity_rad_s"][-1], r["load_velocity_rad_s"][-1]], w_expected, rtol=1e-9)
    assert_allclose(backend.plant.bending_state[1::2], w_expected, rtol=1e-9)
    assert_allclose(backend.plant.bending_state[0::2], 0.0, atol=1e-12)


# -------------------------------------------------------------- off when absent


def eq_1_matrices(rig: Rig) -> tuple[np.ndarray, np.ndarray]:
    """A and B_cmd of eq. (1) with friction and lag in the simulator's state order, written
    out here with the same float operations: equal to the last bit."""
    p = rig.plant
    im, il, lag = p.motor_inertia_kg_m2, load_inertia(rig), p.current_loop_lag_s
    k, b = p.shaft_stiffness_nm_per_rad, p.shaft_damping_nm_s_per_rad
    cm, cl = p.motor_viscous_friction_nm_s_per_rad, p.load_viscous_friction_nm_s_per_rad
    a = np.zeros((7, 7))  # pm, pl, th, wm, wl, tm, tl
    a[0, 3] = a[2, 3] = a[1, 4] = 1.0
    a[2, 4] = -1.0
    a[3, 2:5] = np.array([-k, -(b + cm), b]) / im
    a[4, 2:5] = np.array([k, b, -(b + cl)]) / il
    a[3, 5], a[4, 6] = 1.0 / im, 1.0 / il
    a[5, 5] = a[6, 6] = -1.0 / lag
    b_cmd = np.zeros((7, 2))
    b_cmd[5, 0] = b_cmd[6, 1] = 1.0 / lag
    return a, b_cmd


@pytest.mark.parametrize("rig_file", sorted((PRESETS / "rigs").glob("sim-*.yaml")), ids=lambda p: p.stem)
def test_without_modes_the_plant_is_the_two_mass_one(rig_file: Path):
    rig = load_rig(rig_file)[0]
    if rig.sim.bending_modes:
        rig = rig.model_copy(update={"sim": rig.sim.model_copy(update={"bending_modes": []})})
    states, a, b_cmd, _ = continuous_model(rig.plant, rig.sim.bending_modes)
    expected_a, expected_b = eq_1_matrices(rig)
    assert states == ("pm", "pl", "th", "wm", "wl", "tm", "tl")
    assert_array_equal(a, expected_a)
    assert_array_equal(b_cmd, expected_b)
    backend = SimBackend(rig)
    assert backend.plant.bending_state == [] and "bs[" not in backend.plant.step_source
    friction = rig.sim.coulomb_friction  # the step holds the stick-slip friction, modes or none
    coulomb_nm = (friction.motor_nm, friction.load_nm) if friction else (0.0, 0.0)
    assert backend.plant.step_source == TwoMassPlant(rig.plant, rig.period_s, (), coulomb_nm).step_source
    assert "bending" not in describe_options(rig)


def test_modes_are_off_by_default_and_named_when_on():
    assert SimOptions().bending_modes == []
    assert describe_options(make_rig(sim={"bending_modes": TWO_MODES})) == "bending modes at 1500, 2600 rad/s"


# -------------------------------------------------------------- validation


def write_rig(folder: Path, modes: list[dict], period_s: float = 0.001) -> Path:
    data = rig_data()
    data["period_s"], data["sim"] = period_s, {"bending_modes": modes}
    path = folder / "bent.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


NYQUIST = math.pi / 0.001


def lowest_rad_s(motor_share: float) -> float:
    """sqrt(k (1/Im1 + 1/Il)) of sim-paper with `motor_share` of Im split off."""
    p = make_rig().plant
    return math.sqrt(p.shaft_stiffness_nm_per_rad * (1 / (p.motor_inertia_kg_m2 * (1 - motor_share))
                                                     + 1 / p.load_inertia_kg_m2))


LOWEST = f"above {lowest_rad_s(MODE['inertia_share']):.1f} rad/s"  # 264.5 rad/s


@pytest.mark.parametrize(("modes", "field", "allowed"), [
    ([{**MODE, "frequency_rad_s": 200.0}], "sim.bending_modes.0.frequency_rad_s", LOWEST),
    ([{**MODE, "frequency_rad_s": 264.0}], "sim.bending_modes.0.frequency_rad_s", LOWEST),  # above 263.4 of Im
    ([{**MODE, "frequency_rad_s": NYQUIST}], "sim.bending_modes.0.frequency_rad_s", "below 3141.6 rad/s"),
    ([{**MODE, "damping_ratio": 1e-6}], "sim.bending_modes.0.damping_ratio", "allowed: at least "),
    ([{**MODE, "damping_ratio": 0.0}], "sim.bending_modes.0.damping_ratio", "greater than 0"),
    ([{**MODE, "inertia_share": 0.6}], "sim.bending_modes.0.inertia_share", "less than or equal to 0.5"),
    ([{**MODE, "inertia_share": 0.45}] * 2, "sim.bending_modes", "below 0.9"),
    (TWO_MODES[::-1], "sim.bending_modes.1.frequency_rad_s", "increasing frequency"),
    ([{**MODE, "frequency_rad_s": 1500.0, "inertia_share": 0.2}, {**MODE, "frequency_rad_s": 1510.0,
      "inertia_share": 0.2}], "sim.bending_modes.1.frequency_rad_s", "further apart"),
    ([{**MODE, "side": "shaft"}], "sim.bending_modes.0.side", "'motor' or 'load'"),
    ([{**MODE, "frequency_hz": 300.0}], "sim.bending_modes.0.frequency_hz", "Extra inputs are not permitted"),
], ids=["below-resonance", "between-resonances", "at-nyquist", "too-little-damping", "no-damping",
        "share", "shares", "order", "too-close", "side", "unknown-key"])
def test_bad_modes_are_refused_naming_file_field_and_what_is_allowed(tmp_path, modes, field, allowed):
    path = write_rig(tmp_path, modes)
    with pytest.raises(ConfigError) as caught:
        load_rig(path)
    problem = caught.value.problems[0]
    assert problem.startswith(f"{path}: {field}: ") and allowed in problem, problem


def test_the_least_damping_offered_is_the_least_allowed(tmp_path):
    """The shaft's own damping b and the friction already damp the mode a little: the
    message's bound is where the mode's own damper b_j reaches zero."""
    with pytest.raises(ConfigError) as caught:
        load_rig(write_rig(tmp_path, [{**MODE, "damping_ratio": 1e-6}]))
    least = float(caught.value.problems[0].rsplit("at least ", 1)[1])
    assert 1e-6 < least < 1e-3
    load_rig(write_rig(tmp_path, [{**MODE, "damping_ratio": least * 1.01}]))
    with pytest.raises(ConfigError, match="damping_ratio"):
        load_rig(write_rig(tmp_path, [{**MODE, "damping_ratio": least * 0.99}]))


def test_the_lowest_frequency_is_where_the_modes_shaft_stiffness_begins(tmp_path):
    """Just above it the mode shares the two-mass resonance's damping (0.02): give it more."""
    close = {**MODE, "damping_ratio": 0.05}
    load_rig(write_rig(tmp_path, [{**close, "frequency_rad_s": lowest_rad_s(0.05) * 1.001}]))
    with pytest.raises(ConfigError, match=LOWEST):
        load_rig(write_rig(tmp_path, [{**close, "frequency_rad_s": lowest_rad_s(0.05) * 0.999}]))


def test_the_nyquist_limit_follows_the_period(tmp_path):
    """2000 rad/s is fine at 1 kHz but aliases at 500 Hz (pi / 2 ms = 1571 rad/s)."""
    load_rig(write_rig(tmp_path, [MODE]))
    with pytest.raises(ConfigError, match=r"bending_modes\.0\.frequency_rad_s: .*below 1570\.8 rad/s"):
        load_rig(write_rig(tmp_path, [MODE], period_s=0.002))


def test_a_plant_built_around_the_schema_refuses_bad_modes_too():
    """Rigs are checked by the schema; a plant given modes directly checks them itself."""
    rig = make_rig()
    bad = [BendingMode.model_construct(**{**MODE, "damping_ratio": 1e-6})]  # unvalidated
    with pytest.raises(BackendError, match=r"sim\.bending_modes\.0\.damping_ratio: .* allowed: at least"):
        TwoMassPlant(rig.plant, rig.period_s, bad)
