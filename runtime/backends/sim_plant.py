"""The simulator's linear two-mass plant: the exact step of runtime.design.discretisation
compiled into float code.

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
from typing import TYPE_CHECKING, Any

import numpy as np

from runtime.config.bending import BendingModeError
from runtime.config.schema import PlantParams
from runtime.design.discretisation import DiscreteModel, discretise
from runtime.errors import BackendError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from runtime.config.schema import BendingMode

_ATTRIBUTE = {  # generated-code name -> TwoMassPlant attribute
    "pm": "motor_position_rad", "pl": "load_position_rad",
    "wm": "motor_velocity_rad_s", "wl": "load_velocity_rad_s",
    "tm": "motor_torque_nm", "tl": "load_torque_nm",
}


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
