"""The linear two-mass plant, discretised exactly at the loop period: the one model the
simulator and every design share.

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

Build time only: the simulator (runtime/backends/sim_plant.py) compiles this step into
float code; the designs (state feedback, robust synthesis, the loop model, the
identification's models) start from the same matrices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import expm

from runtime.config.bending import BranchShaft, branch_shafts
from runtime.config.schema import PlantParams

if TYPE_CHECKING:
    from collections.abc import Sequence

    from runtime.config.schema import BendingMode

# The continuous state. The twist th = phi_m - phi_l is redundant with the two positions;
# keeping it as a state lets every velocity row use it instead of the absolute positions,
# which the dynamics do not depend on (the positions' columns of Phi are unit vectors).
_STATE_LAG = ("pm", "pl", "th", "wm", "wl", "tm", "tl")
_STATE_NO_LAG = ("pm", "pl", "th", "wm", "wl")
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
