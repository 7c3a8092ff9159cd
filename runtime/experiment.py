"""An experiment's block chain, built from a validated preset and run once per cycle.

One cycle (DESIGN section 4): estimators -> reference -> controller -> filters ->
+ feedforward; the safety supervisor comes after, in the loop. Positions of a
position experiment are relative to where the motor stood at the start.
"""

from __future__ import annotations

from array import array

from runtime import channels as ch
from runtime.backends.base import Sensors
from runtime.blocks.estimators import EncoderVelocity
from runtime.config.load import LIVE_TUNABLE, Experiment
from runtime.design.preset_blocks import build_cascade, build_velocity_loop, make_reference
from runtime.stages import CourseStages, uses_course
from runtime.errors import CommandRefused
from runtime.ident.player import ExcitationPlayer


class _Zero:
    """The reference of an absent signal."""

    def at(self, t_s: float) -> tuple[float, float, float]:
        return 0.0, 0.0, 0.0


class ExperimentChain:
    """Reference, velocity estimate and controller of one experiment."""

    def __init__(self, experiment: Experiment) -> None:
        preset, rig = experiment.preset, experiment.rig
        self.preset = preset
        self.duration_s = preset.duration_s
        self.period_s = rig.period_s
        spec = preset.controller
        limit = min(rig.limits.torque_limit_nm, preset.safety.torque_limit_nm or rig.limits.torque_limit_nm)
        self.is_position = preset.kind == "position"
        inertia = rig.plant.motor_inertia_kg_m2 + rig.plant.total_load_inertia_kg_m2
        if self.is_position:
            self.controller = build_cascade(spec, rig.period_s, limit, inertia)
            # the velocity feedback law, whose gains are tuned: the PID, or LQR, MIMO, H-infinity in its place
            self.velocity_law = self.controller.velocity_loop.pid
        else:
            self.controller = build_velocity_loop(spec, rig.period_s, limit)
            self.velocity_law = self.controller.pid
        self.reference = make_reference(preset.reference)
        self.load_torque = make_reference(preset.load_torque) if preset.load_torque else _Zero()
        source = spec.velocity_source
        self.estimator = EncoderVelocity(source.cutoff_hz, rig.period_s) if source.type == "encoder" else None
        self.origin_rad = 0.0
        self.excitation = ExcitationPlayer(preset.excitation, rig.period_s) if preset.excitation else None
        # the course's stages (issue 7): shaper, prefilter, filters, feedforward, load feedback
        self.course = CourseStages(experiment, self.reference, limit) if uses_course(preset) else None
        if self.course is not None:
            self.reference = self.course.reference
            if self.course.state_feedback is not None:  # LQR + observer in the place of the velocity PID
                self.controller = self.velocity_law = self.course.state_feedback
            if self.course.mimo is not None:  # both motors, modal: in the place of the velocity PID
                self.controller = self.velocity_law = self.course.mimo
            if self.course.robust is not None:  # H-infinity / H2 in the place of the velocity PID
                self.controller = self.velocity_law = self.course.robust

    def start(self, sensors: Sensors) -> None:
        """Initialise every block from the measured state, so nothing jumps."""
        self.origin_rad = sensors.motor_position_rad
        if self.estimator is not None:
            self.estimator.reset(sensors.motor_position_rad)
        if self.is_position:
            self.controller.reset(sensors.motor_position_rad, sensors.motor_velocity_rad_s)
        else:
            self.velocity_law.reset(0.0)
        if self.excitation is not None:
            self.excitation.reset()
        if self.course is not None:
            self.course.start(sensors)

    def step(self, t_s: float, s: Sensors, row: array) -> tuple[float, float]:
        """Motor and load torque requests for this cycle; writes the chain's signals."""
        velocity = s.motor_velocity_rad_s if self.estimator is None else self.estimator.update(s.motor_position_rad)
        value, rate, accel = self.reference.at(t_s)
        course = self.course
        if course is not None:
            value, rate, accel = course.reference_at(t_s)
            velocity = course.measure(velocity, s)
        if self.is_position:
            position_ref = self.origin_rad + value
            torque = self.controller.update(position_ref, rate, accel, s.motor_position_rad, velocity)
            velocity_ref = self.controller.velocity_ref
            row[ch.REF_POS] = position_ref
            row[ch.REF_VEL] = rate
            row[ch.ERR_POS] = position_ref - s.motor_position_rad
        else:
            torque = self.controller.update(value, velocity)
            velocity_ref = value
            row[ch.REF_VEL] = value
        if course is not None:
            torque = course.control(torque)
            course.publish(row, self.origin_rad)
        pid = self.velocity_law
        row[ch.ERR_VEL] = velocity_ref - velocity
        row[ch.CTRL_VREF] = velocity_ref
        row[ch.CTRL_VEST] = velocity
        row[ch.CTRL_P] = pid.p_term
        row[ch.CTRL_I] = pid.i_term
        row[ch.CTRL_D] = pid.d_term
        row[ch.CTRL_OUT] = torque
        disturbance = self.load_torque.at(t_s)[0]
        row[ch.DIST] = disturbance
        if course is not None:  # with MIMO the second motor also controls
            disturbance = course.load_command(disturbance)
        if self.excitation is not None:
            return self.excitation.apply(torque, disturbance, row)
        return torque, disturbance

    def set_param(self, path: str, value: float) -> None:
        """Change a live-tunable parameter between two cycles, without a bump.

        Raises:
            CommandRefused: the path is not tunable in this experiment.
        """
        if path not in LIVE_TUNABLE:
            raise CommandRefused(f"{path} cannot be tuned live")
        section, name = path.split(".")[1:]
        if section == "velocity":
            self.velocity_law.set_gain(name, value)
        elif self.is_position:
            self.controller.set_position_param(name, value)
        else:
            raise CommandRefused(f"{path}: this experiment has no position loop")


def build_chain(experiment: Experiment) -> ExperimentChain:
    """The experiment's block chain, its designs (syntheses, lifted ILC) done.

    Raises:
        CommandRefused: a design that cannot be built from this spec (the message says why).
    """
    try:
        return ExperimentChain(experiment)
    except ValueError as error:
        raise CommandRefused(f"{experiment.preset.name}: {error}") from error
