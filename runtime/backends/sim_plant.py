"""The linear two-mass plant of the simulator, discretised exactly at the loop period.

Continuous model, eq. (1) of the paper plus viscous friction on each side (DESIGN 5):

    Im * dw_m/dt = tau_m - k*(phi_m - phi_l) - b*(w_m - w_l) - c_m*w_m + extra_m
    Il * dw_l/dt = tau_l + k*(phi_m - phi_l) + b*(w_m - w_l) - c_l*w_l + extra_l
    tau2 * dtau_x/dt = u_x(t - delay) - tau_x        (current loop, model (7); tau2 = 0: none)

With higher bending modes on (`sim.bending_modes`, runtime.config.bending) each mode j is a
mass J_j split off the inertia of its side x (motor or load) behind a shaft k_j, b_j, hung on
the mass that side's drive and encoder act on:

    I_x1 * dw_x/dt = (the row of side x above) - sum_j [k_j*th_j + b_j*(w_x - w_j)],  I_x1 = I_x - sum J_j
    J_j  * dw_j/dt = k_j*th_j + b_j*(w_x - w_j),   th_j = phi_x - phi_j

with states th_j, w_j ("tb<j>", "wb<j>") after the others; without modes the model, its
matrices and its generated step are exactly those of the two masses.

The commands u are zero-order held over a period and reach the drives after the network
delay d = n*T + frac. Over one period the previous delayed command acts for `frac`, the new
one for T - frac, so the exact step is

    x[k+1] = Phi x[k] + G_old u[k-n-1] + G_new u[k-n] + G_extra extra[k]

with Phi, G_old, G_new, G_extra from matrix exponentials of augmented matrices (modified
z-transform). The extra torques (the simulator's nonlinear terms) act on the masses directly
and are held over the step.

Coulomb friction with stiction (`coulomb_nm`, the simulator's friction term) is part of the
step, because sticking depends on where the step ends: with the friction torques f held over
the period, the velocities at its end are w_ = w_free + G f (G: the velocity rows of G_extra).
The friction is the torque that would bring the mass to rest at the end of the step,
f = -G^-1 w_free, if that is within the Coulomb level on each side (the mass sticks: a torque
below breakaway holds it, exactly at rest); else the side that needs more slips at the
Coulomb level, opposing its motion, and the other side's friction is solved given it. At
speed the torque to stop within a period is far above the level, so this is plain Coulomb
friction; near zero speed it neither chatters nor creeps (an implicit, velocity-stop form of
Karnopp's stick-slip model, with breakaway level = Coulomb level).

CPython evaluates the step every cycle, so `TwoMassPlant` compiles it at construction into
one function of plain float arithmetic: coefficients are literals, structurally zero terms
are not written, the load drive's and the extra torques' terms are skipped while they are
zero. `step_source` holds the generated code.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.linalg import expm

from runtime.config.bending import BendingModeError, BranchShaft, branch_shafts
from runtime.config.schema import PlantParams
from runtime.errors import BackendError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from runtime.config.schema import BendingMode

# The continuous state. The twist th = phi_m - phi_l is redundant with the two positions;
# keeping it as a state lets every velocity row use it instead of the absolute positions,
# which the dynamics do not depend on (the positions' columns of Phi are unit vectors).
_STATE_LAG = ("pm", "pl", "th", "wm", "wl", "tm", "tl")
_STATE_NO_LAG = ("pm", "pl", "th", "wm", "wl")
_ATTRIBUTE = {  # generated-code name -> TwoMassPlant attribute
    "pm": "motor_position_rad", "pl": "load_position_rad",
    "wm": "motor_velocity_rad_s", "wl": "load_velocity_rad_s",
    "tm": "motor_torque_nm", "tl": "load_torque_nm",
}
_DELAY_ROUNDING = 1e-9  # delays within this share of a period of a whole number are whole


@dataclass(frozen=True)
class DiscreteModel:
    """The exact step of the linear plant; rows and columns follow `states`."""

    states: tuple[str, ...]
    phi: np.ndarray  # (n, n)
    gamma_old: np.ndarray  # (n, 2): previous delayed command (motor, load), acts for frac_s
    gamma_new: np.ndarray  # (n, 2): current delayed command, acts for period_s - frac_s
    gamma_extra: np.ndarray  # (n, 2): extra torques on the masses, held over the period
    whole_delay_periods: int
    frac_delay_s: float


def split_delay(delay_s: float, period_s: float) -> tuple[int, float]:
    """Network delay as whole periods plus a fraction of a period in [0, period_s)."""
    periods = delay_s / period_s
    whole = round(periods)
    if abs(periods - whole) <= _DELAY_ROUNDING:
        return whole, 0.0
    whole = math.floor(periods)
    return whole, delay_s - whole * period_s


def continuous_model(plant: PlantParams, bending_modes: Sequence[BendingMode] = ()
                     ) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
    """(states, A, B_cmd, B_extra) of eq. (1) with viscous friction and the current lag,
    and the higher bending modes if any are given (raises BendingModeError for bad ones)."""
    lag_s = plant.current_loop_lag_s
    branches = branch_shafts(plant, bending_modes)
    states = (_STATE_LAG if lag_s > 0.0 else _STATE_NO_LAG) + _bending_states(len(branches))
    i = {name: n for n, name in enumerate(states)}
    im, il = _drive_inertias(plant, branches)
    a = _mechanics(plant, i, im, il)
    _add_branches(a, i, {"wm": im, "wl": il}, branches)
    b_extra = np.zeros((len(states), 2))
    b_extra[i["wm"], 0], b_extra[i["wl"], 1] = 1.0 / im, 1.0 / il
    if lag_s == 0.0:  # no current loop: the commands are the torques on the masses
        return states, a, b_extra.copy(), b_extra
    a[i["wm"], i["tm"]], a[i["wl"], i["tl"]] = 1.0 / im, 1.0 / il
    a[i["tm"], i["tm"]] = a[i["tl"], i["tl"]] = -1.0 / lag_s  # first-order current loop, eq. (7)
    b_cmd = np.zeros((len(states), 2))
    b_cmd[i["tm"], 0] = b_cmd[i["tl"], 1] = 1.0 / lag_s
    return states, a, b_cmd, b_extra


def _bending_states(count: int) -> tuple[str, ...]:
    """Twist and velocity of each mode's mass."""
    return tuple(name for j in range(count) for name in (f"tb{j}", f"wb{j}"))


def _drive_inertias(plant: PlantParams, branches: list[BranchShaft]) -> tuple[float, float]:
    """(Im, Il) of the masses the drives and encoders act on: Il with the flywheel, both less
    the bending modes' masses (with no mode exactly the plant's numbers)."""
    im = plant.motor_inertia_kg_m2 - sum(br.inertia_kg_m2 for br in branches if br.side == "motor")
    il = plant.total_load_inertia_kg_m2 - sum(br.inertia_kg_m2 for br in branches if br.side == "load")
    return im, il


def _mechanics(plant: PlantParams, i: dict[str, int], im: float, il: float) -> np.ndarray:
    """A of the two masses and the shaft, eq. (1) plus viscous friction c_m, c_l."""
    k, b = plant.shaft_stiffness_nm_per_rad, plant.shaft_damping_nm_s_per_rad
    cm, cl = plant.motor_viscous_friction_nm_s_per_rad, plant.load_viscous_friction_nm_s_per_rad
    a = np.zeros((len(i), len(i)))
    a[i["pm"], i["wm"]] = a[i["th"], i["wm"]] = a[i["pl"], i["wl"]] = 1.0
    a[i["th"], i["wl"]] = -1.0
    a[i["wm"], [i["th"], i["wm"], i["wl"]]] = np.array([-k, -(b + cm), b]) / im
    a[i["wl"], [i["th"], i["wm"], i["wl"]]] = np.array([k, b, -(b + cl)]) / il
    return a


def _add_branches(a: np.ndarray, i: dict[str, int], inertia: dict[str, float], branches: list[BranchShaft]) -> None:
    """The modes' masses on their shafts, hung on the motor or load mass (module docstring);
    `inertia`: of the mass at "wm" and at "wl"."""
    for j, br in enumerate(branches):
        node = "wm" if br.side == "motor" else "wl"
        tb, wb, wx = i[f"tb{j}"], i[f"wb{j}"], i[node]
        k, b = br.stiffness_nm_per_rad, br.damping_nm_s_per_rad
        a[tb, wx], a[tb, wb] = 1.0, -1.0
        a[wb, [tb, wx, wb]] = np.array([k, b, -b]) / br.inertia_kg_m2
        a[wx, [tb, wx, wb]] += np.array([-k, -b, b]) / inertia[node]  # the mode's shaft pulls back


def hold_integrals(a: np.ndarray, b: np.ndarray, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{A t}, int_0^t e^{A s} ds B) for t = duration_s, from one augmented expm."""
    n, m = b.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = a * duration_s, b * duration_s
    e = expm(augmented)
    return e[:n, :n], e[:n, n:]


def _reach(a: np.ndarray) -> np.ndarray:
    """0/1 matrix of the entries of e^{A t} that can be non-zero: the closure of A's pattern."""
    reach = ((a != 0.0) | np.eye(len(a), dtype=bool)).astype(int)
    while True:
        grown = ((reach @ reach) > 0).astype(int)
        if (grown == reach).all():
            return reach
        reach = grown


def _drop_structural_zeros(matrix: np.ndarray, reach: np.ndarray, pattern: np.ndarray) -> None:
    """Zero the round-off in entries that are zero in exact arithmetic, so none is compiled."""
    matrix[(reach @ (pattern != 0.0).astype(int)) == 0] = 0.0


def discretise(plant: PlantParams, period_s: float, bending_modes: Sequence[BendingMode] = ()) -> DiscreteModel:
    """Exact ZOH discretisation with the fractional network delay (modified z-transform)."""
    states, a, b_cmd, b_extra = continuous_model(plant, bending_modes)
    whole, frac_s = split_delay(plant.network_delay_s, period_s)
    phi, gamma_extra = hold_integrals(a, b_extra, period_s)
    phi_late, gamma_new = hold_integrals(a, b_cmd, period_s - frac_s)  # new command: the end
    gamma_old = np.zeros_like(gamma_new)
    if frac_s > 0.0:  # previous command: the first frac_s, then carried over the rest
        gamma_old = phi_late @ hold_integrals(a, b_cmd, frac_s)[1]
    reach = _reach(a)
    _drop_structural_zeros(phi, reach, np.eye(len(a)))
    for gamma, b in ((gamma_old, b_cmd), (gamma_new, b_cmd), (gamma_extra, b_extra)):
        _drop_structural_zeros(gamma, reach, b)
    phi[:2, :2] = np.eye(2)  # positions integrate velocities: their columns are unit vectors
    return DiscreteModel(states, phi, gamma_old, gamma_new, gamma_extra, whole, frac_s)


# ----------------------------------------------------------------- compiled step

_OPTIONAL_GROUPS = (  # terms skipped while all their variables are zero (see `step_source`)
    ("tl", "ul_o", "ul_n"),  # the load drive, idle in most experiments
    ("motor_extra_nm", "load_extra_nm"),  # the nonlinear torques, none on an ideal rig
)


def compile_function(source: str, name: str, namespace: dict[str, Any]) -> Callable[..., Any]:
    """Compile generated `source` and return its function `name`; `namespace` is its globals."""
    exec(compile(source, f"<motionbench generated {name}>", "exec"), namespace)  # noqa: S102
    return namespace[name]


def literal(value: float) -> str:
    """An exact Python literal of a finite float for generated code.

    repr of a finite float reads back bit for bit; repr of inf or nan would compile into
    a name (`inf`, `nan`) the generated code does not have, so they are refused here.

    Raises:
        BackendError: the value is not finite (a plant the schema should have refused).
    """
    number = float(value)
    if not math.isfinite(number):
        raise BackendError(f"simulator: a coefficient of the generated model is {number!r}; the rig's plant "
                           "parameters give no finite discretisation at this period")
    return repr(number)


def linear_sum(terms: list[tuple[float, str]], first: str = "") -> str:
    """Source of first + c1*v1 + c2*v2 + ... with the coefficients as exact literals."""
    text = first
    for coefficient, variable in terms:
        sign = "-" if coefficient < 0.0 else "+"
        text += f" {sign} {literal(abs(coefficient))}*{variable}" if text else f"{literal(coefficient)}*{variable}"
    return text or "0.0"


def _columns(model: DiscreteModel) -> list[tuple[np.ndarray, str]]:
    """(column of the step matrix, source name of the variable it multiplies)."""
    i = {name: n for n, name in enumerate(model.states)}
    columns = [(model.phi[:, i[s]], s) for s in model.states[2:]]  # th, velocities, torques
    columns += [(model.gamma_old[:, 0], "um_o"), (model.gamma_old[:, 1], "ul_o")]
    columns += [(model.gamma_new[:, 0], "um_n"), (model.gamma_new[:, 1], "ul_n")]
    columns += [(model.gamma_extra[:, 0], "motor_extra_nm"), (model.gamma_extra[:, 1], "load_extra_nm")]
    return columns


def _row_lines(model: DiscreteModel, rows: list[str]) -> list[str]:
    """x_next = Phi x + G u, one line per row and group, structural zeros left out."""
    i = {name: n for n, name in enumerate(model.states)}
    columns = _columns(model)
    optional = {v for group in _OPTIONAL_GROUPS for v in group}
    lines = []
    for row in rows:
        base = [(float(c[i[row]]), v) for c, v in columns if c[i[row]] != 0.0 and v not in optional]
        lines.append(f"{row}_ = {linear_sum(base, row if row in ('pm', 'pl') else '')}")
    for group in _OPTIONAL_GROUPS:
        guarded, used = [], set()
        for row in rows:
            terms = [(float(c[i[row]]), v) for c, v in columns if c[i[row]] != 0.0 and v in group]
            guarded += [f"    {row}_ += {linear_sum(terms)}"] if terms else []
            used |= {v for _, v in terms}
        if guarded:  # all of them zero: every guarded term is zero
            lines += [f"if {' or '.join(v for v in group if v in used)}:"] + guarded
    return lines


def _delay_lines(model: DiscreteModel) -> tuple[list[str], list[str]]:
    """Lines before and after the update that run the delay line of both commands."""
    before = ["um_n = motor_torque_cmd_nm", "ul_n = load_torque_cmd_nm"]
    if model.whole_delay_periods > 0:  # ring of the last n commands, written in place
        before = ["j = p._ring_index",
                  "um_n = rm[j]", "rm[j] = motor_torque_cmd_nm",
                  "ul_n = rl[j]", "rl[j] = load_torque_cmd_nm",
                  f"p._ring_index = 0 if j == {model.whole_delay_periods - 1} else j + 1"]
    after = []
    if model.frac_delay_s > 0.0:  # the command that acts over the first frac_s of the period
        before += ["um_o = p._motor_cmd_old", "ul_o = p._load_cmd_old"]
        after = ["p._motor_cmd_old = um_n", "p._load_cmd_old = ul_n"]
    return before, after


def _clamp_lines(name: str, level_nm: float) -> list[str]:
    """`name` clamped to [-level_nm, level_nm]."""
    return [f"if {name} > {literal(level_nm)}: {name} = {literal(level_nm)}",
            f"elif {name} < {literal(-level_nm)}: {name} = {literal(-level_nm)}"]


def _friction_lines(model: DiscreteModel, rows: list[str], coulomb_nm: tuple[float, float]) -> list[str]:
    """Stick-slip Coulomb friction fm, fl (module docstring) added to the rows' results."""
    i = {name: n for n, name in enumerate(model.states)}
    g = model.gamma_extra[[i["wm"], i["wl"]], :]  # end velocities per N*m of extra torque
    fm_nm, fl_nm = coulomb_nm
    lines: list[str] = []
    if fm_nm > 0.0 and fl_nm > 0.0:
        inv = np.linalg.inv(g)  # both at rest at the end of the step
        lines += [f"fm = -({linear_sum([(inv[0, 0], 'wm_'), (inv[0, 1], 'wl_')])})",
                  f"fl = -({linear_sum([(inv[1, 0], 'wm_'), (inv[1, 1], 'wl_')])})",
                  f"if fm > {literal(fm_nm)} or fm < {literal(-fm_nm)}:",  # the motor slips
                  f"    fm = {literal(fm_nm)} if fm > 0.0 else {literal(-fm_nm)}",
                  f"    fl = -(wl_ + {literal(g[1, 0])}*fm) * {literal(1.0 / g[1, 1])}",
                  *(f"    {line}" for line in _clamp_lines("fl", fl_nm)),
                  f"elif fl > {literal(fl_nm)} or fl < {literal(-fl_nm)}:",  # the load slips
                  f"    fl = {literal(fl_nm)} if fl > 0.0 else {literal(-fl_nm)}",
                  f"    fm = -(wm_ + {literal(g[0, 1])}*fl) * {literal(1.0 / g[0, 0])}",
                  *(f"    {line}" for line in _clamp_lines("fm", fm_nm))]
    else:  # one side only: its own stop torque, clamped
        name, row, col, level = ("fm", "wm_", 0, fm_nm) if fm_nm > 0.0 else ("fl", "wl_", 1, fl_nm)
        lines += [f"{name} = -{row} * {literal(1.0 / g[col, col])}", *_clamp_lines(name, level)]
    used = [(col, name) for col, name, level in ((0, "fm", fm_nm), (1, "fl", fl_nm)) if level > 0.0]
    for row in rows:
        terms = [(float(model.gamma_extra[i[row], col]), name) for col, name in used
                 if model.gamma_extra[i[row], col] != 0.0]
        lines += [f"{row}_ += {linear_sum(terms)}"] if terms else []
    return lines


def step_source(model: DiscreteModel, coulomb_nm: tuple[float, float] = (0.0, 0.0)) -> str:
    """Source of `step(motor_torque_cmd_nm, load_torque_cmd_nm, motor_extra_nm, load_extra_nm)`;
    with `coulomb_nm` (motor, load) > 0 the step holds the stick-slip friction of those sides."""
    lag = "tm" in model.states
    before, after = _delay_lines(model)
    load = ["pm = p.motor_position_rad", "pl = p.load_position_rad", "th = pm - pl",
            "wm = p.motor_velocity_rad_s", "wl = p.load_velocity_rad_s"]
    load += ["tm = p.motor_torque_nm", "tl = p.load_torque_nm"] if lag else []
    modes = [s for s in model.states if s.startswith(("tb", "wb"))]  # bs: TwoMassPlant.bending_state
    load += [f"{s} = bs[{n}]" for n, s in enumerate(modes)]
    rows = ["pm", "pl", "wm", "wl"] + (["tm", "tl"] if lag else []) + modes
    store = [f"p.{_ATTRIBUTE[r]} = {r}_" for r in rows if r in _ATTRIBUTE]
    store += [f"bs[{n}] = {s}_" for n, s in enumerate(modes)]
    store += [] if lag else ["p.motor_torque_nm = um_n", "p.load_torque_nm = ul_n"]
    friction = _friction_lines(model, rows, coulomb_nm) if max(coulomb_nm) > 0.0 else []
    body = before + load + _row_lines(model, rows) + friction + store + after
    return ("def step(motor_torque_cmd_nm, load_torque_cmd_nm, motor_extra_nm=0.0, load_extra_nm=0.0):\n"
            + "".join(f"    {line}\n" for line in body))


class TwoMassPlant:
    """Exact discretisation of the linear two-mass plant at period_s.

    The state is read from plain float attributes: `motor_position_rad`,
    `motor_velocity_rad_s`, `load_position_rad`, `load_velocity_rad_s`, and
    `motor_torque_nm`, `load_torque_nm`, the torques the drives apply after the network
    delay and the current-loop lag. Tests and fault injection may also set them between
    steps.

    `step(motor_torque_cmd_nm, load_torque_cmd_nm, motor_extra_nm=0.0, load_extra_nm=0.0)`
    advances the plant by one period: the commands enter the delay line, the extra torques
    act on the masses directly over this period. It is compiled per instance (see the
    module docstring); its source is `step_source`.

    `coulomb_nm`: the Coulomb (and breakaway) friction levels [N*m] of the motor and load
    masses, held inside `step` (stick-slip, see the module docstring); (0, 0): none.

    With `bending_modes` the plant carries their states in `bending_state`, a list
    [th_0, w_0, th_1, w_1, ...] (twist phi_side - phi_j [rad] and velocity [rad/s] of each
    mode's mass), changed in place by `step`.
    """

    __slots__ = (
        "_load_cmd_old",
        "_motor_cmd_old",
        "_ring_index",
        "_ring_load",
        "_ring_motor",
        "bending_state",
        "load_position_rad",
        "load_torque_nm",
        "load_velocity_rad_s",
        "model",
        "motor_position_rad",
        "motor_torque_nm",
        "motor_velocity_rad_s",
        "period_s",
        "step",
        "step_source",
    )

    def __init__(self, plant: PlantParams, period_s: float, bending_modes: Sequence[BendingMode] = (),
                 coulomb_nm: tuple[float, float] = (0.0, 0.0)) -> None:
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise BackendError(f"simulator period must be a positive number of seconds, got {period_s!r}")
        self.period_s = period_s
        try:
            self.model = discretise(plant, period_s, bending_modes)
        except BendingModeError as exc:
            raise BackendError(f"simulator: sim.{exc}") from None
        self._ring_motor = [0.0] * self.model.whole_delay_periods
        self._ring_load = [0.0] * self.model.whole_delay_periods
        self.bending_state = [0.0] * (2 * len(bending_modes))
        self.step_source = step_source(self.model, coulomb_nm)
        namespace = {"p": self, "rm": self._ring_motor, "rl": self._ring_load, "bs": self.bending_state}
        self.step: Callable[..., None] = compile_function(self.step_source, "step", namespace)
        self.reset()

    def reset(self, motor_position_rad: float = 0.0, load_position_rad: float = 0.0) -> None:
        """At rest at the given positions; no torque, the delay line cleared."""
        self.motor_position_rad = float(motor_position_rad)
        self.load_position_rad = float(load_position_rad)
        self.motor_velocity_rad_s = self.load_velocity_rad_s = 0.0
        self.bending_state[:] = [0.0] * len(self.bending_state)  # in place: `step` holds the list
        self.cut_torque()

    def cut_torque(self) -> None:
        """Torque off at once (STO): applied torques zero, commands in flight dropped."""
        self.motor_torque_nm = self.load_torque_nm = 0.0
        self._motor_cmd_old = self._load_cmd_old = 0.0
        self._ring_motor[:] = [0.0] * len(self._ring_motor)  # in place: `step` holds the lists
        self._ring_load[:] = [0.0] * len(self._ring_load)
        self._ring_index = 0

    @property
    def twist_rad(self) -> float:
        """Shaft twist phi_m - phi_l, the spring's deflection in eq. (1)."""
        return self.motor_position_rad - self.load_position_rad
