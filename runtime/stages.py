"""The stages the course adds to an experiment's chain (DESIGN section 4: reference ->
shaper -> prefilter -> controller -> control-action filter -> + feedforward), built once
from a validated preset: the designs from runtime/design/, the blocks they parametrise from
runtime/blocks/; every per-cycle method is plain float arithmetic.

    reference_at(t)   shaped reference (ShapedReference, exact delays), then the prefilter,
                      or with a feedforward the motor references of eq. (9)
    measure(w)        measurement filter on the fed-back velocity
    control(tau)      control-action filter, + feedforward torque, clamped to the limit
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from runtime import channels as ch
from runtime.backends.base import Sensors
from runtime.blocks.biquad import Biquad
from runtime.blocks.dob import DisturbanceObserver
from runtime.blocks.estimators import EncoderVelocity
from runtime.blocks.filters import LowPass1, LowPass2, Passthrough
from runtime.blocks.mimo import ModalTwoMotor
from runtime.blocks.references import Reference
from runtime.blocks.shapers import ShapedReference
from runtime.config import schema
from runtime.config.load import Experiment
from runtime.design.feedforward import default_lead_s, model_inverse_feedforward
from runtime.design.learning_blocks import build_ilc, build_repetitive  # design-time builders, shared with the analysis
from runtime.design.models import design_plant
from runtime.design.preset_blocks import make_course_filter, pid_from_params
from runtime.design.shapers import shaper_impulses
from runtime.design.statefeedback import design_state_feedback, observer_state_feedback
from runtime.errors import CommandRefused

if TYPE_CHECKING:  # for the hints: the builders below import what a preset needs
    from runtime.blocks.statespace import StateSpaceController

Filter = LowPass1 | LowPass2 | Biquad | Passthrough


def uses_course(preset: schema.Preset) -> bool:
    """True when the preset has any section this module builds."""
    return any(x is not None for x in (preset.prefilter, preset.measurement_filter, preset.control_filter,
                                       preset.shaper, preset.feedforward, preset.disturbance_observer,
                                       preset.state_feedback, preset.ilc, preset.repetitive, preset.mimo, preset.robust)) or (
        getattr(preset.controller, "feedback_side", "motor") == "load")


class CourseStages:
    """The course's stages of one experiment (see the module docstring)."""

    def __init__(self, experiment: Experiment, reference: Reference, torque_limit_nm: float) -> None:
        preset, rig = experiment.preset, experiment.rig
        dt = rig.period_s
        self.impulses = shaper_impulses(experiment) if preset.shaper is not None else ()
        self.reference = ShapedReference(reference, self.impulses) if self.impulses else reference
        self.prefilter = None
        if preset.prefilter is not None:
            self.prefilter = tuple(make_course_filter(preset.prefilter, dt) for _ in range(3))
        self.measurement = make_course_filter(preset.measurement_filter, dt)
        self.control_filter = make_course_filter(preset.control_filter, dt)
        self.feedforward = None
        if preset.feedforward is not None:
            plant = design_plant(preset.feedforward.model, rig, experiment.preset_path)
            lead = preset.feedforward.lead_s if preset.feedforward.lead_s is not None else default_lead_s(plant, dt)
            self.feedforward = model_inverse_feedforward(plant, lead)
        self.load_feedback = getattr(preset.controller, "feedback_side", "motor") == "load"
        source = preset.controller.velocity_source
        self.load_estimator = EncoderVelocity(source.cutoff_hz, dt) if source.type == "encoder" else None
        self.limit = torque_limit_nm
        self.target = 0.0  # the load's reference of a feedforward experiment, from the origin
        self.motor_velocity = 0.0  # the motor-side velocity of this cycle, for the DOB
        self.dob = build_dob(experiment, torque_limit_nm) if preset.disturbance_observer is not None else None
        self.state_feedback = (StateFeedbackLoop(experiment, torque_limit_nm)
                               if preset.state_feedback is not None else None)
        self.ilc = build_ilc(experiment) if preset.ilc is not None else None
        spec = preset.repetitive
        self.repetitive = build_repetitive(experiment) if spec is not None else None
        self.repetitive_start_s = spec.start_s if spec is not None else 0.0
        self.velocity_ref = 0.0
        self.mimo = build_mimo(experiment, torque_limit_nm) if preset.mimo is not None else None
        self.robust = build_robust(experiment, torque_limit_nm) if preset.robust is not None else None
        self.ilc_period_s = (preset.ilc.trial_s + preset.ilc.rest_s) if preset.ilc is not None else 0.0
        self.dt = dt
        self.trial = 0  # index of the running trial
        self.sample = -1  # cycle within the trial's learning window, -1 outside
        self.origin_rad = 0.0
        self.position_ref = 0.0  # the preset's position reference from the origin (before ILC)
        self.motor_position = 0.0

    def start(self, s: Sensors) -> None:
        """Filters at rest (the reference starts at zero), the load estimator on the load."""
        for block in (self.prefilter or ()) + (self.measurement, self.control_filter):
            if block is not None:
                block.reset(0.0)
        if self.load_estimator is not None:
            self.load_estimator.reset(s.load_position_rad)
        if self.measurement is not None:
            self.measurement.reset(s.load_velocity_rad_s if self.load_feedback else s.motor_velocity_rad_s)
        if self.dob is not None:
            self.dob.reset(s.motor_velocity_rad_s)
        if self.state_feedback is not None:
            self.state_feedback.reset(s.motor_position_rad)
        self.origin_rad = s.motor_position_rad

    def reference_at(self, t_s: float) -> tuple[float, float, float]:
        """The controller's (value, rate, accel) at t_s."""
        if self.ilc is not None:
            t_s = self._trial_time(t_s)
        value, rate, accel = self.reference.at(t_s)
        self.position_ref = value
        self.velocity_ref = value
        if self.repetitive is not None and not self.repetitive._on and t_s >= self.repetitive_start_s:
            self.repetitive.start()
        if self.sample >= 0:  # serial ILC: the learnt correction goes onto the loop's reference
            value += self.ilc.table[self.sample]
        ff = self.feedforward
        if ff is not None:
            self.target = value
            ff.update(self.reference, t_s)
            return ff.motor_position_ref_rad, ff.motor_velocity_ref_rad_s, 0.0  # its torque replaces J*accel
        pre = self.prefilter
        if pre is not None:  # linear filters commute with d/dt: filter each derivative alike
            return pre[0].update(value), pre[1].update(rate), pre[2].update(accel)
        return value, rate, accel

    def _trial_time(self, t_s: float) -> float:
        """Time within the running trial; at a new trial's first cycle, learn from the last."""
        trial = int(t_s / self.ilc_period_s + 1e-9)
        if trial != self.trial:
            self.trial = trial
            self.ilc.learn()  # at standstill, between trials (outside the learning window)
        local = t_s - trial * self.ilc_period_s
        k = int(local / self.dt + 0.5)
        self.sample = k if k < self.ilc.samples else -1
        return local

    def measure(self, velocity_rad_s: float, s: Sensors) -> float:
        """The velocity fed back: the load's when non-collocated, then the measurement filter."""
        self.motor_velocity = velocity_rad_s
        self.motor_position = s.motor_position_rad
        if self.sample >= 0:
            self.ilc.record(self.sample, self.origin_rad + self.position_ref - s.motor_position_rad)
        if self.state_feedback is not None:
            self.state_feedback.position_rad = s.motor_position_rad  # its only measurement
        if self.mimo is not None:
            self.mimo.load_velocity = s.load_velocity_rad_s
        if self.load_feedback:
            velocity_rad_s = s.load_velocity_rad_s if self.load_estimator is None else self.load_estimator.update(s.load_position_rad)
        return velocity_rad_s if self.measurement is None else self.measurement.update(velocity_rad_s)

    def control(self, torque_nm: float) -> float:
        """Control-action filter and feedforward torque, clamped to +-limit [N*m]."""
        if self.control_filter is not None:
            torque_nm = self.control_filter.update(torque_nm)
        if self.feedforward is not None:
            torque_nm += self.feedforward.torque_nm
        if self.dob is not None:
            torque_nm = self.dob.update(torque_nm, self.motor_velocity)
        if self.repetitive is not None:
            torque_nm += self.repetitive.update(self.velocity_ref - self.motor_velocity)

        limit = self.limit
        return limit if torque_nm > limit else -limit if torque_nm < -limit else torque_nm

    def load_command(self, disturbance_nm: float) -> float:
        """The second motor's torque: the preset's disturbance plus, with MIMO, its share."""
        return disturbance_nm if self.mimo is None else disturbance_nm + self.mimo.load_torque_nm

    def publish(self, row, origin_rad: float) -> None:
        """With a feedforward the recorded reference is the load's motion, with ILC the
        preset's reference before the learnt correction (what is judged)."""
        if self.feedforward is not None:
            row[ch.REF_POS] = origin_rad + self.target
        if self.ilc is not None:  # the preset's reference and its error, not the learnt one's
            row[ch.REF_POS] = origin_rad + self.position_ref
            row[ch.ERR_POS] = origin_rad + self.position_ref - self.motor_position


def build_dob(experiment: Experiment, torque_limit_nm: float) -> DisturbanceObserver:
    """The preset's disturbance observer on the rigid inertia of its design plant."""
    spec, rig = experiment.preset.disturbance_observer, experiment.rig
    plant = design_plant(spec.model, rig, experiment.preset_path)
    inertia = plant.motor_inertia_kg_m2 + plant.total_load_inertia_kg_m2
    return DisturbanceObserver(inertia, spec.cutoff_hz, plant.current_loop_lag_s, plant.network_delay_s,
                               rig.period_s, torque_limit_nm)


class StateFeedbackLoop:
    """The LQR + observer in the place of the velocity loop: update(velocity_ref, velocity)
    like a VelocityLoop (the velocity is ignored: the observer uses the motor position,
    set each cycle by CourseStages.measure). p_term is the state part, i_term the
    integrator's, d_term 0, for the recording."""

    __slots__ = ("block", "position_rad", "p_term", "i_term", "d_term", "pid")

    def __init__(self, experiment: Experiment, torque_limit_nm: float) -> None:
        model, k, l = design_state_feedback(experiment)
        self.block = observer_state_feedback(model, k, l, torque_limit_nm) if l.shape[0] == 7 else None
        if self.block is None:  # observer: reduced
            from runtime.design.reducedobserver import reduced_observer_state_feedback

            self.block = reduced_observer_state_feedback(model, k, l, torque_limit_nm)
        self.position_rad = 0.0
        self.p_term = self.i_term = self.d_term = 0.0
        self.pid = self

    def update(self, velocity_ref: float, velocity_meas: float) -> float:
        u = self.block.update(velocity_ref, self.position_rad)
        self.i_term = self.block.integral_term
        self.p_term = u - self.i_term
        return u

    def reset(self, position_rad: float = 0.0) -> None:
        self.block.reset(position_rad)
        self.position_rad = position_rad

    def set_gain(self, name: str, value: float) -> None:
        raise CommandRefused(f"state feedback has no live {name}: its gains come from the LQR design")


def build_mimo(experiment: Experiment, torque_limit_nm: float) -> ModalTwoMotor:
    """The two-motor modal controller on the rig's inertias, its rigid PID from the preset."""
    preset, rig = experiment.preset, experiment.rig
    pid = pid_from_params(preset.controller.velocity, rig.period_s, 2.0 * torque_limit_nm)  # both motors push
    return ModalTwoMotor(pid, rig.plant.motor_inertia_kg_m2, rig.plant.total_load_inertia_kg_m2,
                         preset.mimo.twist_damping_nm_s_per_rad, torque_limit_nm)


def build_robust(experiment: Experiment, torque_limit_nm: float) -> RobustLoop:
    """The preset's H-infinity / H2 velocity controller (runtime.design.robust)."""
    from runtime.design.robust import design_robust, state_space_controller  # python-control, slycot: build time

    # only the matrices are kept: the chain is built in the server and pickled to the
    # loop process, and python-control's systems do not pickle
    return RobustLoop(state_space_controller(design_robust(experiment), torque_limit_nm))


class RobustLoop:
    """The synthesised controller in the place of the velocity loop: update(velocity_ref,
    velocity) like a VelocityLoop; p_term is its feedthrough part D e, i_term its state
    part C x, d_term 0, for the recording."""

    __slots__ = ("block", "p_term", "i_term", "d_term", "pid")

    def __init__(self, block: StateSpaceController) -> None:
        self.block = block
        self.p_term = self.i_term = self.d_term = 0.0
        self.pid = self

    def update(self, velocity_ref: float, velocity_meas: float) -> float:
        u = self.block.update(velocity_ref - velocity_meas)
        self.i_term = self.block.state_term
        self.p_term = u - self.i_term
        return u

    def reset(self, value: float = 0.0) -> None:
        self.block.reset()

    def set_gain(self, name: str, value: float) -> None:
        raise CommandRefused(f"the robust controller has no live {name}: it comes from the synthesis")
