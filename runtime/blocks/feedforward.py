"""Feedforward of eq. (9): the inverse of the load-side model, from a snap-smooth profile.

Two-mass plant (eq. (1)) with viscous friction, shaft damping b -> 0 as in the paper.
For a desired load motion x_l(t) the shaft must twist by (Il x_l'' + c_l x_l')/k, so

    x_m  = x_l + (Il x_l'' + c_l x_l') / k                        motor position reference
    tau  = Im x_m'' + c_m x_m' + Il x_l'' + c_l x_l'               motor torque
         = c1 x_l'''' + c2 x_l'' + (friction terms)                eq. (9): c1 = Im Il / k, c2 = Im + Il

The current loop (first-order lag tau2) and the network delay are met by evaluating the
torque `lead_s` ahead (runtime.design.feedforward: delay + tau2 + dt/2 by default, the lag
as a dead time and half a period for the zero-order hold). The motor references are not advanced: they are
what the motor position and velocity should be now.
"""

from __future__ import annotations

from runtime.blocks.profiles import derivatives


class ModelInverseFeedforward:
    """After `update(reference, t_s)`: motor_position_ref_rad, motor_velocity_ref_rad_s,
    torque_nm (the feedforward torque) and load_* of the profile."""

    __slots__ = ("motor_inertia", "load_inertia", "stiffness", "motor_friction", "load_friction", "lead_s",
                 "motor_position_ref_rad", "motor_velocity_ref_rad_s", "torque_nm")

    def __init__(self, motor_inertia_kg_m2: float, load_inertia_kg_m2: float, stiffness_nm_per_rad: float,
                 motor_friction_nm_s_per_rad: float, load_friction_nm_s_per_rad: float, lead_s: float) -> None:
        self.motor_inertia = motor_inertia_kg_m2
        self.load_inertia = load_inertia_kg_m2
        self.stiffness = stiffness_nm_per_rad
        self.motor_friction = motor_friction_nm_s_per_rad
        self.load_friction = load_friction_nm_s_per_rad
        self.lead_s = lead_s
        self.motor_position_ref_rad = self.motor_velocity_ref_rad_s = self.torque_nm = 0.0

    @property
    def coefficients(self) -> tuple[float, float]:
        """(c1 [kg^2 m^2 s^2/(N m)... = N*m*s^4/rad], c2 [N*m*s^2/rad]) of eq. (9)."""
        return self.motor_inertia * self.load_inertia / self.stiffness, self.motor_inertia + self.load_inertia

    def motor_motion(self, d: tuple[float, float, float, float, float]) -> tuple[float, float, float]:
        """(x_m, x_m', x_m'') for load derivatives d = (x, v, a, jerk, snap)."""
        il, cl, k = self.load_inertia, self.load_friction, self.stiffness
        x, v, a, j, s = d
        return (x + (il * a + cl * v) / k, v + (il * j + cl * a) / k, a + (il * s + cl * j) / k)

    def torque(self, d: tuple[float, float, float, float, float]) -> float:
        """Motor torque [N*m] that moves the load along d."""
        _, vm, am = self.motor_motion(d)
        return self.motor_inertia * am + self.motor_friction * vm + self.load_inertia * d[2] + self.load_friction * d[1]

    def update(self, reference: object, t_s: float) -> float:
        """Feedforward torque [N*m] for the cycle at t_s; also sets the motor references."""
        xm, vm, _ = self.motor_motion(derivatives(reference, t_s))
        self.motor_position_ref_rad = xm
        self.motor_velocity_ref_rad_s = vm
        self.torque_nm = self.torque(derivatives(reference, t_s + self.lead_s))
        return self.torque_nm
