"""The simulator backend against model (7), the physical model (1) and analytic results.

Conventions: `run` returns the readings taken at the start of each cycle k and writes the
commands of cycle k after them, as the loop does. References are computed here, not with
the simulator's code: python-control for model (7) and eq. (1), and a modified z-transform
written out below for the fractional network delay.
"""

from __future__ import annotations

import math
from pathlib import Path

import control as ct
import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose, assert_array_equal
from scipy.linalg import expm

from runtime.backends.base import PlantBackend, Sensors
from runtime.backends.sim import NOISE_BLOCK_READS, SimBackend
from runtime.backends.sim_plant import TwoMassPlant
from runtime.config.schema import Rig, SimOptions
from runtime.errors import BackendError

PRESETS = Path(__file__).resolve().parents[2] / "presets"
FIELDS = ("motor_position_rad", "motor_velocity_rad_s", "motor_torque_nm",
          "load_position_rad", "load_velocity_rad_s", "load_torque_nm")


NO_VISCOUS_FRICTION = {"motor_viscous_friction_nm_s_per_rad": 0.0, "load_viscous_friction_nm_s_per_rad": 0.0}


def rig_data() -> dict:
    return yaml.safe_load((PRESETS / "rigs" / "sim-paper.yaml").read_text())


def make_rig(plant: dict | None = None, sim: dict | None = None) -> Rig:
    """The sim-paper rig with some plant parameters and the non-idealities replaced."""
    data = rig_data()
    data["plant"].update(plant or {})
    data["sim"] = sim or {}
    return Rig.model_validate(data)


def model_7() -> dict:
    return yaml.safe_load((PRESETS / "models" / "paper-model7.yaml").read_text())["model_7"]


def started(rig: Rig, seed: int | None = None) -> SimBackend:
    backend = SimBackend(rig, seed)
    backend.open()
    backend.enable()
    return backend


def run(backend: SimBackend, motor_nm, load_nm=None) -> dict[str, np.ndarray]:
    """Cycle the backend; readings[k] are read at the start of cycle k, before its write."""
    motor_nm = np.asarray(motor_nm, dtype=float)
    load_nm = np.zeros_like(motor_nm) if load_nm is None else np.asarray(load_nm, dtype=float)
    s, rows = Sensors(), []
    for u_m, u_l in zip(motor_nm.tolist(), load_nm.tolist()):
        backend.read(s)
        rows.append((s.motor_position_rad, s.motor_velocity_rad_s, s.motor_torque_nm,
                     s.load_position_rad, s.load_velocity_rad_s, s.load_torque_nm))
        backend.write(u_m, u_l)
    return dict(zip(FIELDS, np.array(rows).T))


def load_inertia(rig: Rig) -> float:
    """Il with the mounted flywheel, from the rig's numbers (not the schema's property)."""
    p = rig.plant
    return p.load_inertia_kg_m2 + (p.flywheels_kg_m2[p.flywheel] if p.flywheel else 0.0)


def rigid_inertia(rig: Rig) -> float:
    return rig.plant.motor_inertia_kg_m2 + load_inertia(rig)


# ------------------------------------------------------------- independent references


def hold_integrals(a: np.ndarray, b: np.ndarray, t_s: float) -> tuple[np.ndarray, np.ndarray]:
    """e^{A t} and int_0^t e^{A s} ds B."""
    n, m = b.shape
    e = expm(np.block([[a, b], [np.zeros((m, n + m))]]) * t_s)
    return e[:n, :n], e[:n, n:]


def zoh_frf(sys: ct.StateSpace, delay_s: float, period_s: float, w_rad_s: np.ndarray) -> np.ndarray:
    """FRF of the exact ZOH equivalent of sys * exp(-delay s) (modified z-transform)."""
    a, b, c = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
    whole = math.floor(delay_s / period_s + 1e-9)
    frac_s = max(delay_s - whole * period_s, 0.0)
    phi, _ = hold_integrals(a, b, period_s)
    phi_late, g_new = hold_integrals(a, b, period_s - frac_s)
    g_old = phi_late @ hold_integrals(a, b, frac_s)[1]
    z = np.exp(1j * w_rad_s * period_s)[:, None, None]
    x = np.linalg.solve(z * np.eye(len(a)) - phi, g_new + g_old / z)  # x_{k+1} = Phi x + ...
    return (c @ x)[:, 0, 0] * z[:, 0, 0] ** (-whole)


def model_7_tf() -> ct.TransferFunction:
    """Eq. (7) without its delay."""
    m, s = model_7(), ct.tf("s")
    flexible = (s**2 + 2 * m["xi_z"] * m["w_z_rad_s"] * s + m["w_z_rad_s"] ** 2) / (
        s**2 + 2 * m["xi_n"] * m["w_n_rad_s"] * s + m["w_n_rad_s"] ** 2)
    return m["K"] / (m["tau1_s"] * s + 1) * flexible / (m["tau2_s"] * s + 1)


def physical_ss(rig: Rig) -> ct.StateSpace:
    """Eq. (1) plus viscous friction and the current lag; inputs (u_m, u_l), outputs (w_m, w_l)."""
    p = rig.plant
    im, il, lag = p.motor_inertia_kg_m2, load_inertia(rig), p.current_loop_lag_s
    k, b = p.shaft_stiffness_nm_per_rad, p.shaft_damping_nm_s_per_rad
    cm, cl = p.motor_viscous_friction_nm_s_per_rad, p.load_viscous_friction_nm_s_per_rad
    # states: phi_m, w_m, phi_l, w_l, tau_m, tau_l
    a = np.array([[0, 1, 0, 0, 0, 0],
                  [-k / im, -(b + cm) / im, k / im, b / im, 1 / im, 0],
                  [0, 0, 0, 1, 0, 0],
                  [k / il, b / il, -k / il, -(b + cl) / il, 0, 1 / il],
                  [0, 0, 0, 0, -1 / lag, 0],
                  [0, 0, 0, 0, 0, -1 / lag]])
    b_in = np.zeros((6, 2))
    b_in[4, 0] = b_in[5, 1] = 1 / lag
    c = np.zeros((2, 6))
    c[0, 1] = c[1, 3] = 1.0
    return ct.ss(a, b_in, c, np.zeros((2, 2)))


def sampled_step_response(sys, delay_s: float, period_s: float, cycles: int, amplitude: float, inp: int = 0):
    """Output at t = k*T of a step applied at t = 0 that arrives delay_s later.

    python-control simulates the delay-free system on a grid of T/4 (exact for a constant
    input); sample k is its value at k*T - delay.
    """
    sub = 4
    shift = round(delay_s / period_s * sub)
    assert abs(shift - delay_s / period_s * sub) < 1e-9, "the delay must be a multiple of T/4"
    t = np.arange(sub * cycles) * (period_s / sub)
    u = np.zeros((sys.ninputs, len(t)))
    u[inp] = amplitude
    y = np.atleast_2d(ct.forced_response(sys, t, u).outputs)
    samples = sub * np.arange(cycles) - shift
    return np.where(samples >= 0, y[:, np.maximum(samples, 0)], 0.0)


# -------------------------------------------------------------- linear behaviour


def test_frf_matches_zoh_equivalent_of_model_7():
    """Multisine, 4 periods of 2*pi s (transients of the 1.75 rad/s pole die in the first 3)."""
    rig = Rig.model_validate(rig_data())
    period_s, n = rig.period_s, 6284  # n/4 cycles per period: the top bin is pi/(2T)
    bins = np.unique(np.round(np.geomspace(1, n // 4, 32)).astype(int))
    k = np.arange(n)
    schroeder = -np.pi * bins * (bins - 1) / len(bins)
    u = 0.01 * np.cos(2 * np.pi * np.outer(k, bins) / n + schroeder).sum(axis=1)
    y = run(started(rig), np.tile(u, 4))["motor_velocity_rad_s"][-n:]
    measured = np.fft.fft(y)[bins] / np.fft.fft(u)[bins]
    w_rad_s = bins * 2 * np.pi / (n * period_s)
    expected = zoh_frf(ct.ss(model_7_tf()), model_7()["delay_s"], period_s, w_rad_s)
    assert len(bins) >= 20 and w_rad_s[0] < 1.01 and w_rad_s[-1] == pytest.approx(np.pi / (2 * period_s))
    assert_allclose(np.abs(measured) / np.abs(expected), 1.0, rtol=0, atol=0.01)
    assert_allclose(np.degrees(np.angle(measured / expected)), 0.0, rtol=0, atol=1.0)


def test_step_response_matches_model_7():
    """Within 0.1 % of the largest value over 3 s: the rounding of the paper's numbers
    leaves 0.034 % between eq. (1) with the rig's parameters and model (7)."""
    rig = Rig.model_validate(rig_data())
    n, tau_nm = 3000, 0.05
    measured = run(started(rig), np.full(n, tau_nm))["motor_velocity_rad_s"]
    expected = sampled_step_response(model_7_tf(), model_7()["delay_s"], rig.period_s, n, tau_nm)[0]
    assert_allclose(measured, expected, rtol=0, atol=1e-3 * np.abs(expected).max())


@pytest.mark.parametrize("drive", [0, 1], ids=["motor_torque", "load_torque"])
@pytest.mark.parametrize("flywheel", [None, "large"])
def test_step_response_matches_physical_model(drive, flywheel):
    """Both velocities, to 1e-9 of the largest: the same model, discretised by python-control."""
    rig = make_rig(plant={"flywheel": flywheel})
    n, tau_nm = 1500, 0.05
    commands = [np.full(n, tau_nm) if i == drive else np.zeros(n) for i in (0, 1)]
    r = run(started(rig), *commands)
    expected = sampled_step_response(physical_ss(rig), rig.plant.network_delay_s, rig.period_s, n, tau_nm,
                                     drive)
    measured = np.vstack([r["motor_velocity_rad_s"], r["load_velocity_rad_s"]])
    assert_allclose(measured, expected, rtol=0, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("lag_s", [0.0, 0.0012])
@pytest.mark.parametrize("delay_periods", [0.0, 0.25, 0.75, 1.0, 1.75, 3.0])
def test_compiled_step_equals_matrix_step(lag_s, delay_periods):
    """The generated float code is x' = Phi x + G_old u_old + G_new u_new + G_extra e."""
    rig = make_rig(plant={"current_loop_lag_s": lag_s, "network_delay_s": delay_periods * 1e-3})
    plant = TwoMassPlant(rig.plant, rig.period_s)
    m, rng = plant.model, np.random.default_rng(1)
    names = {"pm": "motor_position_rad", "pl": "load_position_rad", "wm": "motor_velocity_rad_s",
             "wl": "load_velocity_rad_s", "tm": "motor_torque_nm", "tl": "load_torque_nm"}
    x, commands = np.zeros(len(m.states)), [np.zeros(2)] * (m.whole_delay_periods + 2)
    for _ in range(60):
        u, extra = rng.normal(size=2), rng.normal(size=2) * (rng.random() < 0.5)
        u[1] *= rng.random() < 0.5  # the load drive idle half the time
        plant.step(u[0], u[1], extra[0], extra[1])
        commands = [u] + commands[:-1]  # commands[j]: the command of j cycles ago
        new, old = commands[m.whole_delay_periods], commands[m.whole_delay_periods + 1]
        x = m.phi @ x + m.gamma_old @ old + m.gamma_new @ new + m.gamma_extra @ extra
        x[m.states.index("th")] = x[0] - x[1]
        state = [getattr(plant, names[s]) for s in m.states if s != "th"]
        assert_allclose(state, [v for s, v in zip(m.states, x) if s != "th"], rtol=1e-12, atol=1e-12)


# -------------------------------------------------------------- analytic checks


@pytest.mark.parametrize("flywheel", [None, "small", "large"])
@pytest.mark.parametrize("drive", [0, 1], ids=["motor_torque", "load_torque"])
def test_rigid_body_acceleration_without_friction(drive, flywheel):
    """Once the flexible mode has died out both masses accelerate at tau / (Im + Il).

    Without viscous friction the mode decays at b*(Im + Il)/(2*Im*Il) = 3.3 1/s: 8 s leave e^-26.
    """
    rig = make_rig(plant={"flywheel": flywheel, **NO_VISCOUS_FRICTION})
    n, tau_nm = 8000, 0.02
    commands = [np.full(n, tau_nm) if i == drive else np.zeros(n) for i in (0, 1)]
    r = run(started(rig), *commands)
    for velocity in (r["motor_velocity_rad_s"], r["load_velocity_rad_s"]):
        accel = np.diff(velocity[-100:]) / rig.period_s
        assert_allclose(accel, tau_nm / rigid_inertia(rig), rtol=1e-6)


@pytest.mark.parametrize("drive", [0, 1], ids=["motor_torque", "load_torque"])
def test_dc_gain_with_viscous_friction(drive):
    """After 25 s (14 time constants of the rigid pole): w = tau / (c_m + c_l), DC of eq. (7)."""
    rig = Rig.model_validate(rig_data())
    p = rig.plant
    n, tau_nm = 25000, 0.03
    commands = [np.full(n, tau_nm) if i == drive else np.zeros(n) for i in (0, 1)]
    r = run(started(rig), *commands)
    w_expected = tau_nm / (p.motor_viscous_friction_nm_s_per_rad + p.load_viscous_friction_nm_s_per_rad)
    assert_allclose([r["motor_velocity_rad_s"][-1], r["load_velocity_rad_s"][-1]], w_expected, rtol=1e-9)
    # the shaft carries what the driven side does not lose to its own friction, eq. (1)
    own_friction = (p.motor_viscous_friction_nm_s_per_rad, p.load_viscous_friction_nm_s_per_rad)[drive]
    shaft_nm = (tau_nm - own_friction * w_expected) * (1 if drive == 0 else -1)
    twist_rad = r["motor_position_rad"][-1] - r["load_position_rad"][-1]
    assert_allclose(twist_rad * p.shaft_stiffness_nm_per_rad, shaft_nm, rtol=1e-6)


def test_load_torque_moves_the_load_first():
    """The second motor drives the load (tau_d in eq. (1)); the motor follows through the shaft."""
    r = run(started(Rig.model_validate(rig_data())), np.zeros(200), np.full(200, 0.05))
    assert (r["load_velocity_rad_s"][3:] > 0).all()
    assert r["load_velocity_rad_s"][5] > 5 * abs(r["motor_velocity_rad_s"][5])
    assert r["motor_velocity_rad_s"][-1] > 0
    assert_array_equal(r["motor_torque_nm"], 0.0)


@pytest.mark.parametrize("lag_s", [0.0, 0.0012])
@pytest.mark.parametrize("delay_periods", [0.0, 0.25, 0.75, 1.0, 1.75, 3.0])
def test_command_reaches_the_velocity_after_the_delay(lag_s, delay_periods):
    """A command written in cycle k first shows in the velocity sampled at k + 1 + floor(d/T)."""
    rig = make_rig(plant={"current_loop_lag_s": lag_s, "network_delay_s": delay_periods * 1e-3})
    k0, u = 5, np.zeros(20)
    u[k0:] = 0.1
    w = run(started(rig), u)["motor_velocity_rad_s"]
    first = k0 + 1 + math.floor(delay_periods + 1e-9)
    assert_array_equal(w[:first], 0.0)
    assert w[first] > 0


@pytest.mark.parametrize("delay_periods", [0.0, 0.25, 0.75, 1.0, 1.75, 3.0])
def test_fractional_delay_splits_the_torque_impulse(delay_periods):
    """No lag, no friction: the momentum Im*w_m + Il*w_l grows by exactly u*(time u acted)."""
    rig = make_rig(plant={"current_loop_lag_s": 0.0, "network_delay_s": delay_periods * 1e-3,
                          **NO_VISCOUS_FRICTION})
    period_s, u_nm, n = rig.period_s, 0.1, 12
    r = run(started(rig), np.full(n, u_nm))
    momentum = (rig.plant.motor_inertia_kg_m2 * r["motor_velocity_rad_s"]
                + load_inertia(rig) * r["load_velocity_rad_s"])
    acted_s = np.clip(np.arange(n) * period_s - delay_periods * period_s, 0.0, None)  # command from t = 0
    assert_allclose(momentum, u_nm * acted_s, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("lag_s", [0.0, 0.0012, 0.005])
@pytest.mark.parametrize("delay_periods", [0.0, 0.75, 2.5])
def test_torque_follows_a_first_order_lag(lag_s, delay_periods):
    """Torque actual at k*T: u * (1 - exp(-(k*T - t0 - d) / tau2)), or the delayed step if tau2 = 0."""
    rig = make_rig(plant={"current_loop_lag_s": lag_s, "network_delay_s": delay_periods * 1e-3})
    k0, n, u_nm = 3, 30, 0.2
    u = np.where(np.arange(n) >= k0, u_nm, 0.0)
    r = run(started(rig), u, -u)
    since_s = (np.arange(n) - k0 - delay_periods) * rig.period_s
    if lag_s > 0:
        expected = np.where(since_s > 0, u_nm * -np.expm1(-np.clip(since_s, 0, None) / lag_s), 0.0)
    else:  # the reading is the torque applied at the end of the previous period
        expected = np.where(np.arange(n) >= k0 + 1 + math.floor(delay_periods), u_nm, 0.0)
    assert_allclose(r["motor_torque_nm"], expected, rtol=1e-12, atol=1e-15)
    assert_allclose(r["load_torque_nm"], -expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("drive", [0, 1], ids=["motor_extra", "load_extra"])
def test_extra_torque_acts_directly_over_the_step(drive):
    """Extra torques bypass delay and lag: momentum e*T after the very step (no friction)."""
    rig = make_rig(plant=NO_VISCOUS_FRICTION)
    plant = TwoMassPlant(rig.plant, rig.period_s)
    extra = [0.0, 0.0]
    extra[drive] = 0.03
    plant.step(0.0, 0.0, *extra)
    momentum = (rig.plant.motor_inertia_kg_m2 * plant.motor_velocity_rad_s
                + load_inertia(rig) * plant.load_velocity_rad_s)
    assert momentum == pytest.approx(0.03 * rig.period_s, rel=1e-12)
    assert (plant.motor_torque_nm, plant.load_torque_nm) == (0.0, 0.0)


# -------------------------------------------------------------- non-idealities


class ExtraTorqueProbe:
    """(extra_m, extra_l) [N*m] the simulator adds over one step from a given state.

    Measured through the plant: the difference between one step with the options and one
    without, from the same state, divided by the step's response to a unit extra torque.
    """

    def __init__(self, sim: dict, drive_on: bool = True) -> None:
        self.backends = [SimBackend(make_rig(sim=sim)), SimBackend(make_rig())]
        for backend in self.backends:
            backend.open()
            if drive_on:
                backend.enable()
        plant = self.backends[1].plant
        unit_response = []
        for extra in ((1.0, 0.0), (0.0, 1.0)):
            plant.reset()
            plant.step(0.0, 0.0, *extra)
            unit_response.append([plant.motor_velocity_rad_s, plant.load_velocity_rad_s])
        self.unit_response = np.array(unit_response).T

    def __call__(self, motor_pos=0.0, load_pos=0.0, motor_vel=0.0, load_vel=0.0) -> np.ndarray:
        velocities = []
        for backend in self.backends:
            p = backend.plant
            p.reset(motor_pos, load_pos)
            p.motor_velocity_rad_s, p.load_velocity_rad_s = motor_vel, load_vel
            backend.write(0.0, 0.0)
            velocities.append([p.motor_velocity_rad_s, p.load_velocity_rad_s])
        return np.linalg.solve(self.unit_response, np.subtract(*velocities))


def test_nonidealities_are_off_by_default():
    """Defaults: no option on; the ideal rig is linear, readings are the exact plant state."""
    defaults = SimOptions()
    assert not defaults.torque_saturation and not defaults.encoder_quantization
    assert (defaults.coulomb_friction, defaults.load_imbalance, defaults.noise) == (None, None, None)
    assert defaults.torque_ripple == [] and defaults.cogging == []
    rig = Rig.model_validate(rig_data())
    u = 0.4 * np.sin(np.arange(800) * 0.05)  # exceeds nothing: no saturation, but large
    single, double = run(started(rig), u, u / 3), run(started(rig), 2 * u, 2 * u / 3)
    for f in FIELDS:
        assert_allclose(double[f], 2 * single[f], rtol=1e-12, atol=1e-15)
    backend = started(rig)
    run(backend, u)
    s = Sensors()
    backend.read(s)
    assert [getattr(s, f) for f in FIELDS] == [getattr(backend.plant, f) for f in FIELDS]
    assert_allclose(ExtraTorqueProbe({})(1.0, 0.9, 5.0, -3.0), 0.0, atol=0)


@pytest.mark.parametrize("drive", [0, 1], ids=["motor", "load"])
@pytest.mark.parametrize("saturation", [True, False])
def test_torque_saturation_clamps_commands(drive, saturation):
    rig = make_rig(sim={"torque_saturation": saturation})
    limit = rig.limits.torque_limit_nm
    u = np.where(np.arange(400) % 200 < 100, 4 * limit, -4 * limit)
    commands = [u if i == drive else np.zeros_like(u) for i in (0, 1)]
    at_limit = run(started(rig), *[c / 4 for c in commands])
    beyond = run(started(rig), *commands)
    torque = beyond[FIELDS[2 + 3 * drive]]
    if saturation:
        for f in FIELDS:
            assert_array_equal(beyond[f], at_limit[f])
        assert np.abs(torque).max() <= limit
    else:
        velocity = FIELDS[1 + 3 * drive]
        assert_allclose(beyond[velocity], 4 * at_limit[velocity], rtol=1e-12, atol=1e-15)
        assert np.abs(torque).max() > 3 * limit


@pytest.mark.parametrize("friction_nm", [(0.02, 0.0), (0.0, 0.02), (0.01, 0.015)],
                         ids=["motor", "load", "both"])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_coulomb_friction_opposes_motion_at_speed(friction_nm, sign):
    """Steady state under a constant torque: tau - sign(w)*(Fc_m + Fc_l) = (c_m + c_l)*w."""
    coulomb = {"motor_nm": friction_nm[0], "load_nm": friction_nm[1]}
    rig = make_rig(sim={"coulomb_friction": coulomb})
    p, tau_nm = rig.plant, sign * 0.2
    w = run(started(rig), np.full(25000, tau_nm))["motor_velocity_rad_s"][-1]
    viscous = p.motor_viscous_friction_nm_s_per_rad + p.load_viscous_friction_nm_s_per_rad
    assert_allclose(w, (tau_nm - sign * sum(friction_nm)) / viscous, rtol=1e-9)


@pytest.mark.parametrize("velocity_rad_s", [-3.0, -0.5, -0.02, 0.0, 0.02, 0.45, 7.0])
def test_coulomb_friction_is_the_full_level_at_any_speed_a_step_cannot_stop(velocity_rad_s):
    """No smoothing ramp: a mass that one period's friction cannot stop feels the whole level
    (stopping 0.02 rad/s within a period takes ~0.005 N*m on the motor, ~0.02 N*m on the
    load, over twice their levels); at rest with nothing pushing, none."""
    coulomb = {"motor_nm": 0.002, "load_nm": 0.001}
    probe = ExtraTorqueProbe({"coulomb_friction": coulomb})
    torques = probe(motor_vel=velocity_rad_s, load_vel=-velocity_rad_s)
    assert_allclose(torques, [-0.002 * np.sign(velocity_rad_s), 0.001 * np.sign(velocity_rad_s)],
                    rtol=1e-9, atol=1e-13)


HARMONICS = [[(6, 0.003, 0.0)], [(50, 0.001, 0.4), (100, 0.0005, -1.0)]]


@pytest.mark.parametrize("harmonics", HARMONICS, ids=["order6", "orders50+100"])
@pytest.mark.parametrize("kind", ["torque_ripple", "cogging"])
def test_ripple_and_cogging_are_harmonics_of_the_motor_angle(kind, harmonics):
    sim = {kind: [{"order": o, "amplitude_nm": a, "phase_rad": ph} for o, a, ph in harmonics]}
    probe, probe_off = ExtraTorqueProbe(sim), ExtraTorqueProbe(sim, drive_on=False)
    angles = np.linspace(0.0, 2 * np.pi, 13) + 0.123  # off the zeros of sin(order * angle)
    fundamental_rad = 2 * np.pi / harmonics[0][0]
    measured = np.array([probe(phi, phi - 0.01 * i) for i, phi in enumerate(angles)])
    shifted = np.array([probe(phi + fundamental_rad, -2.0) for phi in angles])
    expected = sum(a * np.sin(o * angles + ph) for o, a, ph in harmonics)
    assert_allclose(measured[:, 0], expected, rtol=1e-9, atol=1e-12)
    assert_allclose(shifted[:, 0], measured[:, 0], rtol=1e-9, atol=1e-12)  # period 2*pi/order
    assert_allclose(measured[:, 1], 0.0, atol=1e-12)  # nothing on the load
    off = np.array([probe_off(phi, phi) for phi in angles])
    # cogging is magnetic and stays with the drive off; ripple comes with the current
    assert_allclose(off[:, 0], expected if kind == "cogging" else 0.0, rtol=1e-9, atol=1e-12)


def test_ripple_makes_the_velocity_periodic_in_motor_angle():
    """At speed, the velocity error against the ideal run repeats every 2*pi/order of motor angle."""
    order = 8
    rig = make_rig(sim={"torque_ripple": [{"order": order, "amplitude_nm": 0.005}]})
    n = 20000
    rippled, ideal = run(started(rig), np.full(n, 0.2)), run(started(make_rig()), np.full(n, 0.2))
    error = rippled["motor_velocity_rad_s"] - ideal["motor_velocity_rad_s"]
    angle = rippled["motor_position_rad"]
    tail = slice(n // 2, None)  # ~80 rad/s, well after the start
    spectrum = np.abs(np.fft.rfft(error[tail] * np.hanning(n - n // 2)))
    speed_rad_s = np.mean(np.diff(angle[tail])) / rig.period_s
    peak_hz = np.argmax(spectrum[1:]) + 1
    ripple_hz = order * speed_rad_s / (2 * np.pi)
    assert peak_hz / ((n - n // 2) * rig.period_s) == pytest.approx(ripple_hz, rel=0.02)


@pytest.mark.parametrize("phase_rad", [0.0, 0.7])
def test_imbalance_is_periodic_in_the_load_angle(phase_rad):
    probe = ExtraTorqueProbe({"load_imbalance": {"amplitude_nm": 0.02, "phase_rad": phase_rad}})
    angles = np.linspace(-np.pi, 3 * np.pi, 17) + 0.05
    on_load = np.array([probe(0.3, phi) for phi in angles])
    on_motor = np.array([probe(phi, 0.3) for phi in angles])
    assert_allclose(on_load[:, 1], 0.02 * np.sin(angles + phase_rad), rtol=1e-9, atol=1e-12)
    assert_allclose(on_load[:, 0], 0.0, atol=1e-12)
    assert_allclose(on_motor[:, 1], 0.02 * np.sin(0.3 + phase_rad), rtol=1e-9)  # motor angle: no effect


@pytest.mark.parametrize("counts", [20000, 1024])
def test_encoder_positions_are_multiples_of_a_count(counts):
    rig = make_rig(sim={"encoder_quantization": True, "encoder_counts_per_rev": counts})
    u = 0.05 * np.sign(np.sin(np.arange(3000) * 0.004))
    quantised, ideal = run(started(rig), u, -u / 2), run(started(make_rig()), u, -u / 2)
    q_rad = 2 * np.pi / counts
    for side in ("motor", "load"):
        position = quantised[f"{side}_position_rad"]
        true = ideal[f"{side}_position_rad"]
        assert_allclose(position / q_rad, np.round(position / q_rad), rtol=0, atol=1e-6)
        assert ((true - position >= -1e-12) & (true - position < q_rad)).all()
        assert len(np.unique(np.round(position / q_rad))) > 10  # it did move over many counts
        assert_array_equal(quantised[f"{side}_velocity_rad_s"], ideal[f"{side}_velocity_rad_s"])
    counts_ideal = ideal["motor_position_rad"] / q_rad
    assert np.abs(counts_ideal - np.round(counts_ideal)).max() > 0.1  # not quantised without the option


NOISE = {"position_rad": 2e-4, "velocity_rad_s": 0.05, "torque_nm": 0.0}


def noisy_readings(seed: int | None, rig_seed: int = 7, cycles: int = 3 * NOISE_BLOCK_READS):
    rig = make_rig(sim={"noise": NOISE, "seed": rig_seed})
    return run(started(rig, seed), np.zeros(cycles))


def test_noise_has_the_set_standard_deviation():
    """At rest every reading is noise: sample std within 4 % (the estimate's own spread is 0.6 %)."""
    r = noisy_readings(None)
    for side in ("motor", "load"):
        for field in ("position_rad", "velocity_rad_s"):
            sigma = NOISE[field]
            x = r[f"{side}_{field}"]
            assert np.std(x) == pytest.approx(sigma, rel=0.04)
            assert abs(np.mean(x)) < 5 * sigma / np.sqrt(len(x))
        assert_array_equal(r[f"{side}_torque_nm"], 0.0)  # sigma 0: no noise drawn
    channels = np.vstack([r[f] for f in FIELDS if not f.endswith("torque_nm")])
    assert np.abs(np.corrcoef(channels) - np.eye(4)).max() < 0.05  # independent channels


def test_same_seed_same_readings_other_seed_other_readings():
    first, again = noisy_readings(None), noisy_readings(None)
    override = noisy_readings(7, rig_seed=99)  # seed argument overrides rig.sim.seed
    other = noisy_readings(8)
    for f in FIELDS:
        assert_array_equal(first[f], again[f])
        assert_array_equal(first[f], override[f])
    assert not np.array_equal(first["motor_velocity_rad_s"], other["motor_velocity_rad_s"])


def test_reopening_replays_the_noise():
    backend = started(make_rig(sim={"noise": NOISE}))
    first = run(backend, np.zeros(100))
    backend.open()
    backend.enable()
    assert_array_equal(run(backend, np.zeros(100))["motor_position_rad"], first["motor_position_rad"])


@pytest.mark.parametrize("flywheel", [None, "small", "large"])
def test_flywheel_moves_the_antiresonance(flywheel):
    """The motor-side FRF has its notch at w_z = sqrt(k / Il), eq. (3), Il with the flywheel."""
    rig = make_rig(plant={"flywheel": flywheel})
    n = 6284  # bins 1.0 rad/s apart
    bins = np.arange(50, 151)
    u = 0.01 * np.cos(2 * np.pi * np.outer(np.arange(n), bins) / n - np.pi * bins**2 / len(bins)).sum(axis=1)
    y = run(started(rig), np.tile(u, 4))["motor_velocity_rad_s"][-n:]
    gain = np.abs(np.fft.fft(y)[bins] / np.fft.fft(u)[bins])
    w_rad_s = bins * 2 * np.pi / (n * rig.period_s)
    w_z = math.sqrt(rig.plant.shaft_stiffness_nm_per_rad / load_inertia(rig))
    assert abs(w_rad_s[np.argmin(gain)] - w_z) <= 1.0
    assert gain.min() < 0.05 * np.median(gain)


# -------------------------------------------------------------- lifecycle


def test_lifecycle_commands_ignored_until_enabled():
    backend = SimBackend(Rig.model_validate(rig_data()))
    assert isinstance(backend, PlantBackend)
    assert backend.period_s == 0.001
    s = Sensors()
    for call in (lambda: backend.read(s), lambda: backend.write(0.1, 0.0), backend.enable):
        with pytest.raises(BackendError, match=r"open\(\)"):
            call()
    backend.disable()  # safe at any time
    backend.open()
    idle = run(backend, np.full(50, 0.3), np.full(50, 0.3))
    for f in FIELDS:
        assert_array_equal(idle[f], 0.0)
    backend.enable()
    moving = run(backend, np.full(50, 0.3))
    assert moving["motor_velocity_rad_s"][-1] > 1.0


def test_disable_cuts_torque_at_once_and_drops_commands_in_flight():
    rig = make_rig(plant={"network_delay_s": 0.003})
    backend = started(rig)
    run(backend, np.full(100, 0.2))
    backend.disable()
    after = run(backend, np.full(500, 0.2), np.full(500, 0.2))
    assert_array_equal(after["motor_torque_nm"], 0.0)
    assert_array_equal(after["load_torque_nm"], 0.0)
    w = after["motor_velocity_rad_s"]
    assert w[0] > 1.0 and 0 < w[-1] < w[0]  # coasts down on viscous friction
    backend.enable()
    resumed = run(backend, np.zeros(10))  # the 0.2 N*m written before disable never arrives
    assert_array_equal(resumed["motor_torque_nm"], 0.0)


def test_status_and_close():
    rig = make_rig(sim={"torque_saturation": True, "encoder_quantization": True})
    backend = SimBackend(rig)
    assert backend.status().kind == "sim"
    assert (backend.status().opened, backend.status().enabled) == (False, False)
    backend.open()
    backend.enable()
    status = backend.status()
    assert (status.kind, status.opened, status.enabled) == ("sim", True, True)
    assert "saturation" in status.detail and "encoder" in status.detail
    assert "ideal" in SimBackend(make_rig()).status().detail
    run(backend, np.full(10, 0.1))
    backend.close()
    backend.close()  # twice is fine
    assert (backend.status().opened, backend.status().enabled) == (False, False)
    with pytest.raises(BackendError, match="not open"):
        backend.read(Sensors())
    backend.open()  # a fresh run: at rest at zero
    assert backend.plant.motor_velocity_rad_s == 0.0 and backend.plant.motor_position_rad == 0.0


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_command_is_refused(bad):
    backend = started(make_rig())
    with pytest.raises(BackendError, match="not finite"):
        backend.write(bad, 0.0)
    with pytest.raises(BackendError, match="not finite"):
        backend.write(0.0, bad)
    assert backend.plant.motor_velocity_rad_s == 0.0


def test_bad_construction_arguments():
    with pytest.raises(BackendError, match="seed"):
        SimBackend(make_rig(), seed=-1)
    with pytest.raises(BackendError, match="period"):
        TwoMassPlant(make_rig().plant, 0.0)
