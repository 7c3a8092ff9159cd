"""MIMO control with both motors (paper, section 4.2): modal decoupling of the two-mass bench.

The motor torque tau_m and the load-side motor's torque tau_l split into a rigid-body part
and a twist part. With J = Im + Il:

    w_rigid = (Im w_m + Il w_l) / J                    velocity of the centre of inertia
    tau_sum = PID(r - w_rigid)                         moves the rigid body (both motors push)
    tau_m   = (Im / J) tau_sum - c (w_m - w_l)
    tau_l   = (Il / J) tau_sum + c (w_m - w_l)

Splitting tau_sum in proportion to the inertias accelerates both masses alike, so it does not
twist the shaft; the opposite torques c (w_m - w_l) act on the twist alone, like a damper
across the shaft (flexible-mode damping c (1/Im + 1/Il) / (2 w_n)). Per cycle: plain floats.
"""

from __future__ import annotations

from runtime.blocks.pid import Pid


class ModalTwoMotor:
    """After update: `load_torque_nm` (the second motor's command), `p_term`, `i_term`,
    `d_term` (of the rigid PID), `twist_term_nm`, `output` (the motor's command)."""

    __slots__ = ("pid", "motor_share", "load_share", "damping", "limit", "load_torque_nm", "twist_term_nm",
                 "output", "load_velocity", "p_term", "i_term", "d_term")

    def __init__(self, pid: Pid, motor_inertia: float, load_inertia: float, twist_damping: float,
                 limit_nm: float) -> None:
        total = motor_inertia + load_inertia
        self.pid = pid
        self.motor_share, self.load_share = motor_inertia / total, load_inertia / total
        self.damping = twist_damping
        self.limit = limit_nm
        self.load_velocity = 0.0  # set each cycle before update (CourseStages.measure)
        self.load_torque_nm = self.twist_term_nm = self.output = 0.0
        self.p_term = self.i_term = self.d_term = 0.0

    def update(self, velocity_ref: float, motor_velocity: float) -> float:
        """The motor's torque [N*m]; the second motor's is left in load_torque_nm."""
        wl = self.load_velocity
        rigid = self.motor_share * motor_velocity + self.load_share * wl
        total = self.pid.update(velocity_ref, rigid)
        twist = self.damping * (motor_velocity - wl)
        limit = self.limit
        tm = self.motor_share * total - twist
        tl = self.load_share * total + twist
        self.output = limit if tm > limit else -limit if tm < -limit else tm
        self.load_torque_nm = limit if tl > limit else -limit if tl < -limit else tl
        self.twist_term_nm = twist
        self.p_term, self.i_term, self.d_term = self.pid.p_term, self.pid.i_term, self.pid.d_term
        return self.output

    def reset(self, integral: float = 0.0) -> None:
        self.pid.reset(integral)
        self.load_torque_nm = self.twist_term_nm = self.output = 0.0

    def set_gain(self, name: str, value: float) -> None:
        """The rigid PID's gains are live-tunable like a velocity loop's."""
        self.pid.set_gain(name, value)
