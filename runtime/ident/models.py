"""Frequency responses of the two model structures, as the sampled loop sees them.

The loop holds each torque command over a period (ZOH) and samples the velocities at
the start of the next, so the measured FRF is the exact discretisation of the
continuous model with its fractional delay (modified z-transform), not the
continuous response at s = j w. Both structures go through `sampled_response`:

* model (7): K/(tau1 s + 1) (s^2 + 2 xi_z w_z s + w_z^2)/(s^2 + 2 xi_n w_n s + w_n^2)
  1/(tau2 s + 1) e^{-delay s}, motor torque -> motor velocity;
* the physical two-mass model, eq. (1) plus viscous friction and the current-loop lag
  (`runtime.design.discretisation.continuous_model`), both torques -> both velocities; with a
  rig's `sim.bending_modes` given, the simulator's higher bending modes too (the true
  response of that rig; the fitted structures themselves have none).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.signal import tf2ss

from runtime.design.discretisation import continuous_model, hold_integrals, split_delay
from runtime.config.schema import BendingMode, PlantParams

MODEL7_NAMES = ("K", "tau1_s", "tau2_s", "xi_z", "w_z_rad_s", "xi_n", "w_n_rad_s", "delay_s")
TWO_MASS_NAMES = ("motor_inertia_kg_m2", "load_inertia_kg_m2", "shaft_stiffness_nm_per_rad",
                  "shaft_damping_nm_s_per_rad", "motor_viscous_friction_nm_s_per_rad",
                  "load_viscous_friction_nm_s_per_rad", "current_loop_lag_s", "network_delay_s")


@dataclass(frozen=True)
class StateSpace:
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray


def sampled_response(ss: StateSpace, delay_s: float, period_s: float, w_rad_s: np.ndarray) -> np.ndarray:
    """(F, ny, nu) response of the ZOH-sampled model with input delay at w (rad/s).

    With delay = n T + f: x[k+1] = Phi x[k] + G_new u[k-n] + G_old u[k-n-1], y = C x.
    """
    whole, frac_s = split_delay(max(delay_s, 0.0), period_s)
    phi, _ = hold_integrals(ss.a, ss.b, period_s)
    phi_late, g_new = hold_integrals(ss.a, ss.b, period_s - frac_s)
    g_old = phi_late @ hold_integrals(ss.a, ss.b, frac_s)[1] if frac_s > 0 else np.zeros_like(g_new)
    z = np.exp(1j * w_rad_s * period_s)
    n = len(phi)
    gamma = g_new[None] * z[:, None, None] ** -whole + g_old[None] * z[:, None, None] ** (-whole - 1)
    x = np.linalg.solve(z[:, None, None] * np.eye(n)[None] - phi[None], gamma)
    return ss.c[None] @ x


def model7_state_space(p: dict[str, float]) -> StateSpace:
    """Model (7) without its delay as a state space (one input, one output)."""
    num = p["K"] * np.array([1.0, 2 * p["xi_z"] * p["w_z_rad_s"], p["w_z_rad_s"] ** 2])
    den = np.polymul(np.polymul([p["tau1_s"], 1.0], [1.0, 2 * p["xi_n"] * p["w_n_rad_s"], p["w_n_rad_s"] ** 2]),
                     [p["tau2_s"], 1.0])
    a, b, c, _ = tf2ss(num, den)
    return StateSpace(a, b, c)


def model7_response(p: dict[str, float], period_s: float, w_rad_s: np.ndarray) -> np.ndarray:
    """(F,) sampled response of model (7), motor torque -> motor velocity."""
    return sampled_response(model7_state_space(p), p["delay_s"], period_s, w_rad_s)[:, 0, 0]


def plant_of(p: dict[str, float]) -> PlantParams:
    """Physical parameters as PlantParams, unvalidated (the optimiser may pass any value)."""
    return PlantParams.model_construct(**p)


def two_mass_state_space(plant: PlantParams, bending_modes: Sequence[BendingMode] = ()) -> StateSpace:
    """Both commands -> (motor velocity, load velocity), the simulator's continuous model."""
    states, a, b_cmd, _ = continuous_model(plant, bending_modes)
    c = np.zeros((2, len(states)))
    c[0, states.index("wm")] = c[1, states.index("wl")] = 1.0
    return StateSpace(a, b_cmd, c)


def two_mass_response(plant: PlantParams, period_s: float, w_rad_s: np.ndarray,
                      bending_modes: Sequence[BendingMode] = ()) -> np.ndarray:
    """(F, 2, 2) sampled response: rows motor/load velocity, columns motor/load torque;
    `bending_modes` (a rig's `sim.bending_modes`) adds the simulator's higher modes."""
    return sampled_response(two_mass_state_space(plant, bending_modes), plant.network_delay_s, period_s, w_rad_s)


def model7_from_plant(plant: PlantParams) -> dict[str, float]:
    """Model (7) parameters of a two-mass plant (motor side): poles and zeros of eq. (1).

    Numerator Il s^2 + (b + c_l) s + k gives w_z, xi_z; the cubic denominator splits into
    the rigid pole 1/tau1 and the flexible pair w_n, xi_n; K is the DC gain w_n^2/w_z^2
    times 1/(c_m + c_l).
    """
    im, il = plant.motor_inertia_kg_m2, plant.total_load_inertia_kg_m2
    k, b = plant.shaft_stiffness_nm_per_rad, plant.shaft_damping_nm_s_per_rad
    cm, cl = plant.motor_viscous_friction_nm_s_per_rad, plant.load_viscous_friction_nm_s_per_rad
    num = np.array([il, b + cl, k])
    den = np.polysub(np.polymul([im, b + cm, k], [il, b + cl, k]), np.polymul([b, k], [b, k]))
    den = np.trim_zeros(np.polydiv(den, [1.0, 0.0])[0], "f")  # the s of the positions cancels
    roots = np.roots(den)
    real = roots[np.argmin(np.abs(roots.imag))].real
    pair = roots[np.argmax(roots.imag)]
    w_z = math.sqrt(k / il)
    w_n = abs(pair)
    dc = num[-1] / den[-1]
    return {"K": float(dc * w_n**2 / w_z**2), "tau1_s": float(-1.0 / real), "tau2_s": plant.current_loop_lag_s,
            "xi_z": float((b + cl) / il / (2 * w_z)), "w_z_rad_s": w_z, "xi_n": float(-pair.real / w_n),
            "w_n_rad_s": float(w_n), "delay_s": plant.network_delay_s}
