"""Classical tuning of the velocity loop: modulus optimum and symmetrical optimum
(paper, section 4.2; Kessler's rules as taught for cascaded drives).

The velocity loop sees torque -> velocity. Everything fast (current-loop lag tau2, the
network delay and half a sample period of the zero-order hold) is lumped into one small
time constant T_sigma [s].

Modulus optimum, plant K/((T1 s + 1)(T_sigma s + 1)), T1 >> T_sigma:
    Ti = T1,  kp = T1 / (2 K T_sigma)
    open loop 1/(2 T_sigma s (T_sigma s + 1)): closed-loop damping 1/sqrt(2).

Symmetrical optimum, integrating plant 1/(J s (T_sigma s + 1)) (the rigid bench):
    kp = J / (a T_sigma),  Ti = a^2 T_sigma   (a = 2 the classic choice)
    crossover 1/(a T_sigma), phase margin atan(a) - atan(1/a) (36.9 deg for a = 2).

Both return the gains of runtime.blocks.pid.Pid: kp [N*m*s/rad], ki = kp/Ti [N*m/rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from runtime.config.schema import PlantParams


@dataclass(frozen=True)
class PiGains:
    kp: float  # N*m*s/rad
    ki: float  # N*m/rad
    crossover_rad_s: float  # design crossover of the open loop


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")


def small_time_constant_s(plant: PlantParams, dt_s: float) -> float:
    """T_sigma = current-loop lag + network delay + dt/2 [s]."""
    return plant.current_loop_lag_s + plant.network_delay_s + 0.5 * dt_s


def modulus_optimum(gain: float, time_constant_s: float, small_time_constant: float) -> PiGains:
    """PI for K/((T1 s + 1)(T_sigma s + 1)); gain K [rad/s per N*m], T1 and T_sigma [s]."""
    for name, value in (("gain", gain), ("time_constant_s", time_constant_s), ("small_time_constant", small_time_constant)):
        _positive(name, value)
    kp = time_constant_s / (2.0 * gain * small_time_constant)
    return PiGains(kp, kp / time_constant_s, 1.0 / (2.0 * small_time_constant))


def symmetrical_optimum(inertia_kg_m2: float, small_time_constant: float, a: float = 2.0) -> PiGains:
    """PI for 1/(J s (T_sigma s + 1)); J [kg*m^2], T_sigma [s], a > 1 the symmetry factor."""
    _positive("inertia_kg_m2", inertia_kg_m2)
    _positive("small_time_constant", small_time_constant)
    if not (math.isfinite(a) and a > 1.0):
        raise ValueError(f"symmetrical optimum needs a > 1, got {a!r}")
    kp = inertia_kg_m2 / (a * small_time_constant)
    return PiGains(kp, kp / (a * a * small_time_constant), 1.0 / (a * small_time_constant))


def symmetrical_optimum_phase_margin_deg(a: float) -> float:
    """atan(a) - atan(1/a) in degrees."""
    return math.degrees(math.atan(a) - math.atan(1.0 / a))
