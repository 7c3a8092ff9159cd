"""What a rig's `sim.bending_modes` mean physically: branch masses on the motor or the load.

The shaft and the rotors are a continuum; above the two-mass resonance they have further
bending modes that model (7) leaves out (the paper's unmodelled dynamics, "distributed rotor
elasticity"). Each configured mode j becomes a mass J_j = inertia_share_j * I_side split off
the inertia of its side (`side`: the motor, Im, or the load, Il with the flywheel) and hung
by a stiffer second shaft k_j, b_j on the mass that side's drive and encoder act on:

    I_side1 = I_side - sum_j J_j,   J_j * dw_j/dt = k_j (phi_side - phi_j) + b_j (w_side - w_j)

A motor-side mode (the rotor and the coupling hub against the encoder's end) is what the
motor encoder and the collocated loops see; a load-side mode hides from them behind the soft
torsion bar (at 2000 rad/s the bar passes k / (Im w^2), about 1 %, to the motor) and shows
on the load encoder.

k_j and b_j are chosen so that the whole chain has a pole pair exactly at the configured
frequency and damping ratio, s_j = -xi w + j w sqrt(1 - xi^2). With d_m, d_l the dynamic
stiffnesses of the motor and load masses (each with its branches D_i(s) = Z_i J_i s^2 /
(J_i s^2 + Z_i), Z_i = k_i + b_i s), the characteristic equation d_m d_l - (b s + k)^2 = 0 is
affine in each D_j, so for one mode k_j and b_j follow in closed form; several modes are
placed together by Gauss-Seidel sweeps over the branches. Pure Python: the schema checks rig
files with it, and the console (which reads rigs) must not import the plant's numpy code.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from runtime.config.schema import BendingMode, PlantParams

_SWEEPS = 200  # Gauss-Seidel sweeps for several modes; well-separated modes need a handful
_CONVERGED = 1e-12  # relative change of every k_j (and b_j * w_j) over the last sweep


class BendingModeError(ValueError):
    """A mode the chain cannot have; `index` is its place in `sim.bending_modes`."""

    def __init__(self, index: int, field: str, message: str) -> None:
        super().__init__(f"bending_modes.{index}.{field}: {message}")
        self.index, self.field = index, field


@dataclass(frozen=True)
class BranchShaft:
    """One bending mode as a mass on a shaft, hung on the motor or the load mass."""

    side: str  # "motor" or "load"
    inertia_kg_m2: float
    stiffness_nm_per_rad: float
    damping_nm_s_per_rad: float


def side_inertias_kg_m2(plant: PlantParams, modes: Sequence[BendingMode]) -> tuple[float, float]:
    """(motor, load) inertia the drives' and encoders' masses keep once the modes are split off."""
    motor, load = plant.motor_inertia_kg_m2, plant.total_load_inertia_kg_m2
    return (motor - sum(m.inertia_share * motor for m in modes if m.side == "motor"),  # as the plant
            load - sum(m.inertia_share * load for m in modes if m.side == "load"))  # splits them


def lowest_mode_rad_s(plant: PlantParams, modes: Sequence[BendingMode]) -> float:
    """sqrt(k (1/Im1 + 1/Il1)): the two-mass resonance with the modes' masses split off. A
    mode must lie above it: for one undamped mode exactly where its k_j > 0 begins."""
    motor, load = side_inertias_kg_m2(plant, modes)
    return math.sqrt(plant.shaft_stiffness_nm_per_rad * (1.0 / motor + 1.0 / load))


def branch_shafts(plant: PlantParams, modes: Sequence[BendingMode]) -> list[BranchShaft]:
    """k_j, b_j that put the chain's poles at the modes (see the module docstring).

    Raises:
        BendingModeError: a mode needs a negative stiffness or damping, or the modes lie too
            close together to be placed each on its own.
    """
    shafts = _placed(plant, modes)
    if shafts is None:
        raise BendingModeError(len(modes) - 1, "frequency_rad_s", "the modes lie too close together to place "
                               "each at its own frequency; allowed: modes further apart")
    for n, (mode, shaft) in enumerate(zip(modes, shafts)):
        if shaft.stiffness_nm_per_rad <= 0.0:
            raise BendingModeError(n, "frequency_rad_s", f"{mode.frequency_rad_s} rad/s would need a negative "
                                   "stiffness of the mode's shaft; allowed: a higher frequency")
        if shaft.damping_nm_s_per_rad < 0.0:
            least = _least_damping_ratio(plant, modes, n)
            raise BendingModeError(n, "damping_ratio", f"{mode.damping_ratio} is below the damping the shaft's own "
                                   f"damping and friction already give this mode; allowed: at least {least:.3g}")
    return shafts


def _placed(plant: PlantParams, modes: Sequence[BendingMode]) -> list[BranchShaft] | None:
    """The branches, unchecked; None if the sweeps over several modes do not converge."""
    side_total = {"motor": plant.motor_inertia_kg_m2, "load": plant.total_load_inertia_kg_m2}
    inertias = [m.inertia_share * side_total[m.side] for m in modes]
    poles = [complex(-m.damping_ratio * m.frequency_rad_s, m.frequency_rad_s * math.sqrt(1.0 - m.damping_ratio**2))
             for m in modes]
    shafts = [(j * m.frequency_rad_s**2, 0.0) for j, m in zip(inertias, modes)]  # (k_j, b_j): a start
    for _ in range(_SWEEPS):
        previous = list(shafts)
        for j, s in enumerate(poles):
            shafts[j] = _branch_at(plant, modes, inertias, shafts, j, s)
        if len(modes) == 1 or all(abs(new[0] - old[0]) + abs(new[1] - old[1]) * m.frequency_rad_s
                                  <= _CONVERGED * abs(new[0]) for new, old, m in zip(shafts, previous, modes)):
            return [BranchShaft(m.side, j, kj, bj) for m, j, (kj, bj) in zip(modes, inertias, shafts)]
    return None


def _branch_at(plant: PlantParams, modes: Sequence[BendingMode], inertias: list[float],
               shafts: list[tuple[float, float]], j: int, s: complex) -> tuple[float, float]:
    """(k_j, b_j) that make s a root of the chain with the other branches as they are."""
    k, b = plant.shaft_stiffness_nm_per_rad, plant.shaft_damping_nm_s_per_rad
    motor_inertia, load_inertia = side_inertias_kg_m2(plant, modes)
    node = {"motor": motor_inertia * s * s + (b + plant.motor_viscous_friction_nm_s_per_rad) * s + k,
            "load": load_inertia * s * s + (b + plant.load_viscous_friction_nm_s_per_rad) * s + k}
    for i, ((ki, bi), ji) in enumerate(zip(shafts, inertias)):
        if i != j:  # the other branches, as the node they hang on feels them
            z = ki + bi * s
            node[modes[i].side] += z * ji * s * s / (ji * s * s + z)
    own = modes[j].side
    other = node["load" if own == "motor" else "motor"]
    d = (b * s + k) ** 2 / other - node[own]  # the D_j(s) that makes d_m d_l - (b s + k)^2 zero
    z = d * inertias[j] * s * s / (inertias[j] * s * s - d)  # Z_j = k_j + b_j s at s
    damping = z.imag / s.imag
    return z.real - damping * s.real, damping


def _least_damping_ratio(plant: PlantParams, modes: Sequence[BendingMode], index: int) -> float:
    """The damping ratio of mode `index` at which its b_j is zero (bisection; b_j grows with it)."""
    low, high = 0.0, 0.5
    for _ in range(40):
        middle = 0.5 * (low + high)
        trial = list(modes)
        trial[index] = modes[index].model_copy(update={"damping_ratio": middle})
        shafts = _placed(plant, trial)
        if shafts is not None and shafts[index].damping_nm_s_per_rad >= 0.0:
            high = middle
        else:
            low = middle
    return high
