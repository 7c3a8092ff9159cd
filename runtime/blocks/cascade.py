"""The conventional cascade of the paper (Fig. 5): position P loop over a velocity PID,
both on the motor side, with feedback and torque (current reference) filters.

    velocity_ref = position_kp (x_ref - x) + velocity_feedforward * rate_ref      [rad/s]
    torque_ff    = accel_feedforward * J * accel_ref                              [N*m]
    torque       = torque_filter(Pid(velocity_ref, feedback_filter(w), torque_ff))

The torque feedforward enters the Pid inside its clamp, so anti-windup sees the whole
command; the torque filter then acts on the whole command, feedforward included, and
its output is clamped again because an underdamped LowPass2 can overshoot the limit.
"""

from __future__ import annotations

from runtime.blocks.filters import LowPass1, LowPass2, Passthrough
from runtime.blocks.pid import Pid

Filter = LowPass1 | LowPass2 | Passthrough


class VelocityLoop:
    """Motor-side velocity PID [N*m from rad/s] between its two optional filters."""

    __slots__ = ("pid", "feedback_filter", "torque_filter", "_filter_feedback", "_filter_torque")

    def __init__(
        self, pid: Pid, feedback_filter: Filter | None, torque_filter: Filter | None
    ) -> None:
        self.pid = pid
        self.feedback_filter = feedback_filter or Passthrough()
        self.torque_filter = torque_filter or Passthrough()
        # no filter: the hot path skips the call. The methods are called as methods, not
        # through stored bound methods, which CPython 3.11 calls about 25 % slower
        self._filter_feedback = not isinstance(self.feedback_filter, Passthrough)
        self._filter_torque = not isinstance(self.torque_filter, Passthrough)

    def update(self, velocity_ref: float, velocity_meas: float, torque_ff: float = 0.0) -> float:
        """Torque command [N*m], within +-pid.output_limit."""
        if self._filter_feedback:
            velocity_meas = self.feedback_filter.update(velocity_meas)
        torque = self.pid.update(velocity_ref, velocity_meas, torque_ff)
        if not self._filter_torque:
            return torque
        torque = self.torque_filter.update(torque)
        limit = self.pid.output_limit
        return limit if torque > limit else -limit if torque < -limit else torque

    def reset(self, velocity_meas: float, integral: float = 0.0) -> None:
        """Re-enable without a jump: integrator to `integral`, the feedback filter settled
        on the measured velocity, the torque filter at zero torque (drive was off)."""
        self.pid.reset(integral)
        self.feedback_filter.reset(velocity_meas)
        self.torque_filter.reset(0.0)


class CascadeController:
    """Position P loop -> velocity reference -> VelocityLoop, with rate and accel feedforward.

    After each update `velocity_ref` holds the inner reference [rad/s], and `pid`
    (the velocity loop's) its p_term, i_term, d_term, output and saturated.
    """

    __slots__ = (
        "position_kp", "velocity_feedforward", "velocity_loop", "pid", "velocity_ref",
        "_accel_feedforward", "_inertia", "_torque_per_accel",
    )  # fmt: skip

    def __init__(
        self,
        position_kp: float,
        velocity_loop: VelocityLoop,
        velocity_feedforward: float,
        accel_feedforward: float,
        inertia_kg_m2: float,
    ) -> None:
        if not inertia_kg_m2 > 0.0:
            raise ValueError(f"inertia_kg_m2 must be > 0, got {inertia_kg_m2!r}")
        self.position_kp = position_kp  # 1/s
        self.velocity_feedforward = velocity_feedforward  # share of the profile rate
        self.velocity_loop = velocity_loop
        self.pid = velocity_loop.pid
        self.velocity_ref = 0.0
        self._inertia = inertia_kg_m2
        self.accel_feedforward = accel_feedforward

    @property
    def accel_feedforward(self) -> float:
        """Share of J * profile accel fed forward as torque."""
        return self._accel_feedforward

    @accel_feedforward.setter
    def accel_feedforward(self, share: float) -> None:
        self._accel_feedforward = share
        self._torque_per_accel = share * self._inertia  # N*m per rad/s^2

    def set_position_param(self, name: str, value: float) -> None:
        """Change a position-loop parameter between two cycles.

        The P loop and the feedforward shares hold no state, so the change is bumpless
        up to the new gain acting on the present error.

        Raises:
            ValueError: `name` is not a position-loop parameter.
        """
        if name == "kp":
            self.position_kp = value
        elif name == "velocity_feedforward":
            self.velocity_feedforward = value
        elif name == "accel_feedforward":
            self.accel_feedforward = value
        else:
            raise ValueError(f"no position-loop parameter {name!r}")

    def update(
        self,
        position_ref: float,
        rate_ref: float,
        accel_ref: float,
        position_meas: float,
        velocity_meas: float,
    ) -> float:
        """Torque command [N*m] for this cycle."""
        velocity_ref = (
            self.position_kp * (position_ref - position_meas) + self.velocity_feedforward * rate_ref
        )
        self.velocity_ref = velocity_ref
        return self.velocity_loop.update(
            velocity_ref, velocity_meas, self._torque_per_accel * accel_ref
        )

    def reset(self, position_meas: float, velocity_meas: float) -> None:
        """Re-enable without a jump: integrator at zero, filters settled on the measured
        state, so that with the reference started at the measured state (x_ref = x,
        rate_ref = w, velocity_feedforward = 1, accel_ref = 0) the first command is 0.

        The P loop holds no state; `position_meas` is taken for the caller's symmetry
        with the estimators and the reference, which restart from it.
        """
        del position_meas
        self.velocity_ref = velocity_meas
        self.velocity_loop.reset(velocity_meas)
