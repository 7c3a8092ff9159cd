"""Validated schema of rigs (hardware) and presets (experiments).

Every model is strict: unknown keys, wrong types and non-finite numbers are refused,
and every number carries its unit in its name. `runtime.config.load` turns pydantic's
errors into lines naming the file, the field path and what is allowed.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from runtime.config.bending import branch_shafts, lowest_mode_rad_s

def _in_range(low: float, high: float, unit: str, zero_allowed: bool = False) -> AfterValidator:
    """A physical bound: the simulator's exact discretisation divides by these values and
    compiles the result into code, so a denormal inertia or lag (5e-324) must never pass."""
    allowed = f"0 (off) or [{low:g}, {high:g}] {unit}" if zero_allowed else f"[{low:g}, {high:g}] {unit}"

    def check(value: float) -> float:
        if not (low <= value <= high or (zero_allowed and value == 0.0)):
            raise ValueError(f"{value!r} is outside the physical range; allowed: {allowed}")
        return value

    return AfterValidator(check)


def Physical(low: float, high: float, unit: str, zero_allowed: bool = False) -> object:  # noqa: N802 - a type
    """A float field within [low, high] (or 0 when `zero_allowed`), the range in its message."""
    return Annotated[float, _in_range(low, high, unit, zero_allowed)]


Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Finite = float  # finiteness is enforced by allow_inf_nan=False on every model


class Strict(BaseModel):
    """Base of every schema model: no unknown keys, no coercion, no NaN or infinity."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


# --------------------------------------------------------------------------- rig


class PlantParams(Strict):
    """Physical two-mass model, equations (1) of the paper plus viscous friction."""

    # from a 1e-7 kg*m^2 micro motor to a 1 kg*m^2 flywheel bench
    motor_inertia_kg_m2: Physical(1e-7, 1.0, "kg*m^2")
    load_inertia_kg_m2: Physical(1e-7, 1.0, "kg*m^2")
    shaft_stiffness_nm_per_rad: Physical(1e-3, 1e6, "N*m/rad")
    shaft_damping_nm_s_per_rad: Physical(0.0, 1e3, "N*m*s/rad")
    motor_viscous_friction_nm_s_per_rad: Physical(0.0, 1e3, "N*m*s/rad") = 0.0
    load_viscous_friction_nm_s_per_rad: Physical(0.0, 1e3, "N*m*s/rad") = 0.0
    # first-order torque lag tau2; 1/tau2 enters the model, so off or at least 1 us
    current_loop_lag_s: Physical(1e-6, 0.1, "s", zero_allowed=True) = 0.0
    network_delay_s: Physical(1e-7, 0.1, "s", zero_allowed=True) = 0.0  # command-to-torque dead time
    flywheels_kg_m2: dict[Annotated[str, Field(min_length=1, max_length=64)],
                          Physical(0.0, 1.0, "kg*m^2")] = Field(default_factory=dict)  # extra load inertia
    flywheel: str | None = None  # which of `flywheels_kg_m2` is mounted, None for none

    @model_validator(mode="after")
    def _known_flywheel(self) -> PlantParams:
        if self.flywheel is not None and self.flywheel not in self.flywheels_kg_m2:
            allowed = ", ".join(sorted(self.flywheels_kg_m2)) or "none defined"
            raise ValueError(f"flywheel {self.flywheel!r} is not in flywheels_kg_m2 ({allowed})")
        return self

    @property
    def total_load_inertia_kg_m2(self) -> float:
        extra = self.flywheels_kg_m2.get(self.flywheel, 0.0) if self.flywheel else 0.0
        return self.load_inertia_kg_m2 + extra

    @property
    def resonance_ratio(self) -> float:
        """r = sqrt(1 + Il/Im), eq. (4)."""
        return math.sqrt(1.0 + self.total_load_inertia_kg_m2 / self.motor_inertia_kg_m2)


class Harmonic(Strict):
    """One periodic torque term: amplitude * sin(order * angle + phase)."""

    order: Annotated[int, Field(ge=1, le=1000)]  # periods per revolution
    amplitude_nm: Physical(0.0, 10.0, "N*m")
    phase_rad: Physical(-2 * math.pi, 2 * math.pi, "rad") = 0.0


class CoulombFriction(Strict):
    """Coulomb friction on each mass with stiction at the same level: a torque below it holds
    the mass at rest (runtime/backends/sim_plant.py, the stick-slip step)."""

    motor_nm: Physical(0.0, 10.0, "N*m") = 0.0
    load_nm: Physical(0.0, 10.0, "N*m") = 0.0


class Imbalance(Strict):
    """Gravity torque of an off-centre mass on the load: amplitude * sin(load angle + phase)."""

    amplitude_nm: Physical(0.0, 10.0, "N*m")
    phase_rad: Physical(-2 * math.pi, 2 * math.pi, "rad") = 0.0


class Noise(Strict):
    """White Gaussian measurement noise (standard deviations)."""

    position_rad: Physical(0.0, 1.0, "rad") = 0.0
    velocity_rad_s: Physical(0.0, 100.0, "rad/s") = 0.0
    torque_nm: Physical(0.0, 10.0, "N*m") = 0.0


class BendingMode(Strict):
    """A higher bending mode: a pole pair of the plant at frequency_rad_s with damping_ratio,
    carried by inertia_share of the inertia of `side` (runtime.config.bending: a mass split
    off that side behind a stiffer second shaft). Motor-side modes show in the motor
    encoder's response, load-side ones hide behind the torsion bar and show on the load's."""

    side: Literal["motor", "load"]
    # bounded further, against the plant and the period, by runtime.config.bending (via `Rig`)
    frequency_rad_s: Annotated[float, Field(gt=0, le=1e6)]  # above the two-mass resonance, below pi/period_s
    damping_ratio: Annotated[float, Field(gt=0, le=0.5)]
    inertia_share: Annotated[float, Field(gt=0, le=0.5)]  # of Im, or of Il with the flywheel


class SimOptions(Strict):
    """Switchable non-idealities of the simulator; each is off when absent or disabled."""

    torque_saturation: bool = False  # clamp each drive's torque at limits.torque_limit_nm
    coulomb_friction: CoulombFriction | None = None
    torque_ripple: list[Harmonic] = Field(default_factory=list)  # periodic in motor angle
    cogging: list[Harmonic] = Field(default_factory=list)  # periodic in motor angle
    load_imbalance: Imbalance | None = None  # periodic in load angle
    encoder_quantization: bool = False
    encoder_counts_per_rev: Annotated[int, Field(ge=4, le=1 << 30)] = 20000
    noise: Noise | None = None
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = 0
    # higher bending modes of the shaft (linear: part of the exact discretisation), in
    # increasing frequency; checked against the plant and the period by `Rig`
    bending_modes: Annotated[list[BendingMode], Field(max_length=4)] = Field(default_factory=list)

    @model_validator(mode="after")
    def _modes_ordered(self) -> SimOptions:
        for side in ("motor", "load"):
            shares = sum(m.inertia_share for m in self.bending_modes if m.side == side)
            if shares >= 0.9:
                raise ValueError(f"bending_modes: the {side} side's inertia_share add up to {shares:g}; allowed: "
                                 "below 0.9 (the mass the drive and the encoder act on keeps the rest)")
        for n in range(1, len(self.bending_modes)):
            low, high = self.bending_modes[n - 1].frequency_rad_s, self.bending_modes[n].frequency_rad_s
            if not high > low:
                raise ValueError(f"bending_modes.{n}.frequency_rad_s: {high} rad/s is not above the previous "
                                 f"mode's {low} rad/s; allowed: modes in increasing frequency")
        return self


class Limits(Strict):
    """Hard limits of the rig; a preset may only tighten them."""

    torque_limit_nm: Annotated[float, Field(gt=0, le=100)]
    torque_saturation_trip_s: Annotated[float, Field(gt=0, le=60)] = 0.5
    overspeed_rad_s: Annotated[float, Field(gt=0, le=10000)]
    twist_limit_rad: Annotated[float, Field(gt=0, le=10)]
    standstill_rad_s: Annotated[float, Field(gt=0, le=100)] = 1.0
    safe_stop_decel_rad_s2: Annotated[float, Field(gt=0, le=1e6)] = 300.0
    safe_stop_timeout_s: Annotated[float, Field(gt=0, le=60)] = 2.0
    safe_stop_gain_nm_s_per_rad: Annotated[float, Field(gt=0, le=100)] = 0.02
    heartbeat_timeout_s: Annotated[float, Field(gt=0, le=60)] = 0.5
    # the second layer of interlocks (runtime/safety/interlocks.py, docs/safety.md)
    shaft_torque_limit_nm: Annotated[float, Field(gt=0, le=1000)] | None = None  # twist limit <= this / k
    following_error_min_rad: Annotated[float, Field(gt=0, le=1000)] = 1.0  # window at standstill
    following_error_max_rad: Annotated[float, Field(gt=0, le=1000)] = 5.0  # window at overspeed_rad_s
    encoder_max_step_rad: Annotated[float, Field(gt=0, le=100)] | None = None  # None: 2 * overspeed * period
    overrun_trip_count: Annotated[int, Field(ge=1, le=100000)] = 10  # periods > 1.5 T in a row
    stall_trip_s: Annotated[float, Field(gt=0, le=60)] = 0.05  # one gap between two cycles longer than this
    bus_miss_trip_count: Annotated[int, Field(ge=1, le=100000)] = 3  # working-counter misses in a row
    position_min_rad: Annotated[float, Field(ge=-1e6, le=1e6)] | None = None  # soft limits, both axes
    position_max_rad: Annotated[float, Field(ge=-1e6, le=1e6)] | None = None
    oscillation_window_s: Annotated[float, Field(gt=0, le=10)] = 0.05  # twist envelope and chatter window
    oscillation_growth: Annotated[float, Field(gt=1, le=100)] = 1.3  # peak ratio of successive windows
    oscillation_growing_windows: Annotated[int, Field(ge=1, le=1000)] = 3
    oscillation_floor_rad: Annotated[float, Field(gt=0, le=10)] = 0.005  # twist peaks below this never count
    chatter_sign_changes: Annotated[int, Field(ge=2, le=100000)] = 8  # per window, torque above the floor
    chatter_floor_share: Annotated[float, Field(gt=0, le=1)] = 0.2  # of torque_limit_nm

    @model_validator(mode="after")
    def _soft_limits_ordered(self) -> Limits:
        low, high = self.position_min_rad, self.position_max_rad
        if low is not None and high is not None and not low < high:
            raise ValueError(f"position_min_rad ({low}) must be below position_max_rad ({high})")
        if self.following_error_min_rad > self.following_error_max_rad:
            raise ValueError(f"following_error_min_rad ({self.following_error_min_rad}) must not exceed "
                             f"following_error_max_rad ({self.following_error_max_rad})")
        return self


class EthercatDrive(Strict):
    """One CiA 402 drive on the bus and the scaling of its units to SI."""

    position: Annotated[int, Field(ge=1, le=64)]  # slave position on the bus, 1 = next to the master
    product_code: Annotated[int, Field(ge=0, le=0xFFFFFFFF)]
    revision: Annotated[int, Field(ge=0, le=0xFFFFFFFF)] | None = None  # checked when set
    encoder_counts_per_rev: Annotated[int, Field(ge=4, le=1 << 30)]  # 0x6064 increments per revolution
    rated_torque_nm: Annotated[float, Field(gt=0, le=100)]  # 0x6076: 0x6071/0x6077 are per mille of it
    velocity_rad_s_per_unit: Annotated[float, Field(gt=0, le=1.0)]  # one unit of 0x606C (rpm: 0.10472)
    direction: Literal[1, -1] = 1  # -1 when the drive counts against the bench's positive sense


class EthercatPdo(Strict):
    """Which PDO objects carry the CST mapping (the mapped objects are fixed, DESIGN 8)."""

    rx_pdo: Annotated[int, Field(ge=0x1600, le=0x17FF)] = 0x1600  # outputs, assigned in 0x1C12
    tx_pdo: Annotated[int, Field(ge=0x1A00, le=0x1BFF)] = 0x1A00  # inputs, assigned in 0x1C13


class VirtualDrives(Strict):
    """Virtual drives on a veth pair, started by the backend when none answer."""

    drives_ifname: Annotated[str, Field(min_length=1, max_length=15, pattern=r"^[A-Za-z0-9_.-]+$")]
    start: bool = True  # create the veth pair and start the drives when none are running
    complete_access: bool = True  # whether the drives announce CoE complete access (SII general)
    serial_base: Annotated[int, Field(ge=0, le=0xFFFFFFF0)] = 1


class EthercatOptions(Strict):
    """The EtherCAT bus of a rig: interface, drives, mapping, watchdog, error handling."""

    interface: Annotated[str, Field(min_length=1, max_length=15, pattern=r"^[A-Za-z0-9_.-]+$")]
    vendor_id: Annotated[int, Field(ge=0, le=0xFFFFFFFF)] = 0x000000FB  # Maxon
    motor: EthercatDrive  # drives the motor side (motor 1)
    load: EthercatDrive  # drives the load side (motor 2)
    pdo: EthercatPdo = Field(default_factory=EthercatPdo)
    # auto: complete access where the SII announces it, read back, plain SDO writes if it did not take
    complete_access: Literal["auto", "on", "off"] = "auto"
    # ESC 0x0420 on each drive, in ticks of its divider 0x0400 (the standard 100 µs one written if needed)
    sm_watchdog_ms: Annotated[float, Field(gt=0, le=6000)] = 100.0
    distributed_clocks: bool = False  # SYNC0 at the loop period (drives that need DC)
    wkc_trip_misses: Annotated[int, Field(ge=1, le=1000)] = 3  # misses in a row that trip; fewer hold
    state_check_every: Annotated[int, Field(ge=1, le=100000)] = 100  # cycles between AL state reads (between cycles)
    receive_timeout_us: Annotated[int, Field(ge=50, le=100000)] = 1000
    virtual: VirtualDrives | None = None

    @model_validator(mode="after")
    def _distinct_positions(self) -> EthercatOptions:
        if self.motor.position == self.load.position:
            raise ValueError(f"motor and load drives share slave position {self.motor.position}")
        return self


class RealtimeOptions(Strict):
    """How the loop process waits for its deadlines."""

    # sleep (clock_nanosleep) until spin_us before each deadline, then spin on the clock:
    # the wake-up latency of the kernel's timer leaves the lateness, for spin_us of CPU
    # per cycle (spin_us / period of one core). 0 on a PREEMPT_RT kernel, whose timer
    # wakes in tens of microseconds; a VM or a desktop kernel may wake hundreds late
    spin_us: Annotated[float, Field(ge=0.0, le=1000.0)] = 0.0


class Rig(Strict):
    """A bench: which backend, its physics, its limits and its loop period."""

    name: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")]
    description: Annotated[str, Field(max_length=200)] = ""
    backend: Literal["sim", "ethercat"]
    period_s: Annotated[float, Field(ge=1e-4, le=0.1)]
    plant: PlantParams
    sim: SimOptions = Field(default_factory=SimOptions)
    limits: Limits
    on_console_loss: Literal["safe_stop", "continue"] = "safe_stop"
    # a console whose tmux/screen session has no client attached: an absent operator (console.presence)
    on_console_detach: Literal["safe_stop", "continue"] = "safe_stop"
    allow_unattended: bool = False  # demos may play headless, with no operator (runtime/demo)
    ethercat: EthercatOptions | None = None  # required by backend "ethercat"
    realtime: RealtimeOptions = Field(default_factory=RealtimeOptions)

    @field_validator("realtime")
    @classmethod
    def _spin_within_period(cls, realtime: RealtimeOptions, info: ValidationInfo) -> RealtimeOptions:
        period_s = info.data.get("period_s")
        if period_s is not None and realtime.spin_us * 1e-6 >= 0.5 * period_s:
            raise ValueError(f"realtime.spin_us: {realtime.spin_us} us would spin half the loop period or more; "
                             f"allowed: below {0.5 * period_s * 1e6:g} us (half of period_s)")
        return realtime

    @field_validator("sim")
    @classmethod
    def _bending_modes_fit(cls, sim: SimOptions, info: ValidationInfo) -> SimOptions:
        # a mode below the two-mass resonance would be the resonance itself, one above the
        # Nyquist frequency would alias: the loop could never see it where it is
        plant, period_s = info.data.get("plant"), info.data.get("period_s")
        if not sim.bending_modes or plant is None or period_s is None:
            return sim
        low, high = lowest_mode_rad_s(plant, sim.bending_modes), math.pi / period_s
        for n, mode in enumerate(sim.bending_modes):
            if not low < mode.frequency_rad_s < high:
                raise ValueError(
                    f"bending_modes.{n}.frequency_rad_s: {mode.frequency_rad_s} rad/s is outside what this rig can "
                    f"have; allowed: above {low:.1f} rad/s, the two-mass resonance sqrt(k (1/Im1 + 1/Il1)) with the "
                    f"modes' inertia split off, and below {high:.1f} rad/s, the Nyquist frequency pi/period_s")
        branch_shafts(plant, sim.bending_modes)  # raises BendingModeError (a ValueError) with the field
        return sim

    @model_validator(mode="after")
    def _backend_section(self) -> Rig:
        if self.backend == "ethercat" and self.ethercat is None:
            raise ValueError("backend 'ethercat' needs an 'ethercat' section (interface, motor, load)")
        return self

    @model_validator(mode="after")
    def _twist_limit_from_stiffness(self) -> Rig:
        # the shaft breaks at a torque, not at an angle: a shaft torque limit needs the
        # stiffness k to become a twist limit (twist <= torque / k)
        shaft_nm = self.limits.shaft_torque_limit_nm
        if shaft_nm is None:
            return self
        stiffness = getattr(getattr(self, "plant", None), "shaft_stiffness_nm_per_rad", None)
        if not stiffness:
            raise ValueError("limits.shaft_torque_limit_nm needs plant.shaft_stiffness_nm_per_rad "
                             "to derive the twist limit; give the stiffness or drop the shaft torque limit")
        if self.limits.twist_limit_rad > shaft_nm / stiffness:
            raise ValueError(f"limits.twist_limit_rad ({self.limits.twist_limit_rad} rad) lets the shaft carry "
                             f"{self.limits.twist_limit_rad * stiffness:.4g} N*m, beyond limits.shaft_torque_limit_nm "
                             f"({shaft_nm} N*m); allowed: at most {shaft_nm / stiffness:.4g} rad")
        return self


# ------------------------------------------------------------------- references


class StepRef(Strict):
    type: Literal["step"]
    at_s: NonNegative = 0.0
    value: Annotated[float, Field(ge=-1e4, le=1e4)]


class RampRef(Strict):
    type: Literal["ramp"]
    at_s: NonNegative = 0.0
    slope_per_s: Annotated[float, Field(ge=-1e5, le=1e5)]
    duration_s: Annotated[float, Field(gt=0, le=1e5)]  # then holds its end value


class TrapezoidRef(Strict):
    """Point-to-point move with limited rate and acceleration (rate means velocity
    for a position reference)."""

    type: Literal["trapezoid"]
    at_s: NonNegative = 0.0
    distance: Annotated[float, Field(ge=-1e4, le=1e4)]
    max_rate: Annotated[float, Field(gt=0, le=1e4)]
    max_accel: Annotated[float, Field(gt=0, le=1e7)]


class SCurveRef(Strict):
    """Point-to-point move with limited rate, acceleration and jerk."""

    type: Literal["scurve"]
    at_s: NonNegative = 0.0
    distance: Annotated[float, Field(ge=-1e4, le=1e4)]
    max_rate: Annotated[float, Field(gt=0, le=1e4)]
    max_accel: Annotated[float, Field(gt=0, le=1e7)]
    max_jerk: Annotated[float, Field(gt=0, le=1e10)]


class PolynomialRef(Strict):
    """Rest-to-rest polynomial move of degree 9, smooth to the snap (runtime.blocks.profiles)."""

    type: Literal["polynomial"]
    at_s: NonNegative = 0.0
    distance: Annotated[float, Field(ge=-1e4, le=1e4)]
    duration_s: Annotated[float, Field(gt=0, le=1e4)]


SimpleRef = Annotated[Union[StepRef, RampRef, TrapezoidRef, SCurveRef, PolynomialRef], Field(discriminator="type")]


class SequenceRef(Strict):
    """The sum of its items, each starting at its own `at_s`."""

    type: Literal["sequence"]
    items: Annotated[list[SimpleRef], Field(min_length=1, max_length=100)]


Reference = Annotated[
    Union[StepRef, RampRef, TrapezoidRef, SCurveRef, SequenceRef, PolynomialRef], Field(discriminator="type")
]


# ------------------------------------------------------------------- controllers


class PidParams(Strict):
    """Velocity-loop PID: torque [N*m] from velocity error [rad/s].

    kp in N*m*s/rad, ki in N*m/rad, kd in N*m*s^2/rad; the derivative acts on the
    measurement through a first-order filter of time constant derivative_filter_s.
    """

    kp: Annotated[float, Field(ge=0, le=100)]
    ki: Annotated[float, Field(ge=0, le=1e5)] = 0.0
    kd: Annotated[float, Field(ge=0, le=10)] = 0.0
    derivative_filter_s: Annotated[float, Field(gt=0, le=1)] = 0.0005
    output_limit_nm: Annotated[float, Field(gt=0, le=100)] | None = None  # default: rig limit


class PositionParams(Strict):
    """Position loop of the cascade: velocity reference [rad/s] = kp * position error [rad]."""

    kp: Annotated[float, Field(ge=0, le=1e4)]  # 1/s
    velocity_feedforward: Annotated[float, Field(ge=0, le=1.5)] = 1.0  # share of the profile rate
    accel_feedforward: Annotated[float, Field(ge=0, le=1.5)] = 0.0  # share of J_total * profile accel


class LowPass1(Strict):
    type: Literal["lowpass1"]
    cutoff_hz: Annotated[float, Field(gt=0, le=1e5)]


class LowPass2(Strict):
    type: Literal["lowpass2"]
    cutoff_hz: Annotated[float, Field(gt=0, le=1e5)]
    damping: Annotated[float, Field(gt=0, le=10)] = 0.7071


Filter = Annotated[Union[LowPass1, LowPass2], Field(discriminator="type")]


class EncoderVelocity(Strict):
    """Velocity estimated from encoder positions: backward difference + first-order low-pass."""

    type: Literal["encoder"]
    cutoff_hz: Annotated[float, Field(gt=0, le=1e5)] = 1000.0


class DriveVelocity(Strict):
    """Velocity as reported by the drive (0x606C) or the simulator."""

    type: Literal["drive"]


VelocitySource = Annotated[Union[EncoderVelocity, DriveVelocity], Field(discriminator="type")]


class VelocityPid(Strict):
    """Single velocity loop on the motor side (collocated)."""

    type: Literal["velocity_pid"]
    velocity: PidParams
    velocity_source: VelocitySource = Field(default_factory=lambda: DriveVelocity(type="drive"))
    feedback_filter: Filter | None = None  # on the measured velocity
    torque_filter: Filter | None = None  # on the torque command (current reference)
    feedback_side: Literal["motor", "load"] = "motor"  # load: non-collocated velocity feedback


class Cascade(Strict):
    """Position P loop over a velocity PID loop, both on the motor side."""

    type: Literal["cascade"]
    position: PositionParams
    velocity: PidParams
    velocity_source: VelocitySource = Field(default_factory=lambda: DriveVelocity(type="drive"))
    feedback_filter: Filter | None = None
    torque_filter: Filter | None = None


Controller = Annotated[Union[VelocityPid, Cascade], Field(discriminator="type")]


# ---------------------------------------------------------------- identification


class ExcitationSettings(Strict):
    """Periodic excitation of an identification experiment (runtime/ident, paper 4.1).

    The excitation torque [N*m] is added to the chosen motor's torque from `start_s` on
    (when the velocity loop has reached its operating point): `transient_periods` that
    the estimate discards, then `periods` that it averages. With input 'both' the run
    holds two such blocks, the load's excitation inverted in the second (2x2 FRF, eq. (6)).
    """

    signal: Literal["prbs", "multisine", "chirp"]
    amplitude_nm: Annotated[float, Field(gt=0, le=10)]  # peak torque of each excited motor
    f_min_hz: Annotated[float, Field(gt=0, le=1e5)]  # band of the multisine / chirp, and of the FRF
    f_max_hz: Annotated[float, Field(gt=0, le=1e5)]
    period_s: Annotated[float, Field(gt=0, le=600)] | None = None  # multisine, chirp; PRBS: from its bits
    periods: Annotated[int, Field(ge=1, le=10000)]  # 1 only with realisations > 1
    transient_periods: Annotated[int, Field(ge=0, le=100)] = 1
    start_s: NonNegative = 0.0
    input: Literal["motor", "load", "both"] = "motor"
    loop: Literal["closed", "open"] = "closed"  # open: the controller's torque is not applied
    phases: Literal["schroeder", "low_crest"] = "low_crest"  # multisine phases
    lines: Literal["linear", "log"] = "linear"  # multisine: every bin of the band, or log-spaced
    lines_per_decade: Annotated[int, Field(ge=5, le=10000)] = 100
    prbs_order: Annotated[int, Field(ge=2, le=20)] = 10  # 2^order - 1 bits per period
    prbs_divider: Annotated[int, Field(ge=1, le=1000)] = 1  # loop cycles per bit
    # multisine: realisations with random phases, one after the other, each of
    # transient_periods + periods; with more than one the FRF's uncertainty comes from their
    # spread, which holds the nonlinear distortion (best linear approximation), not only
    # the period-to-period noise that misses what repeats every period (ripple, cogging)
    realisations: Annotated[int, Field(ge=1, le=100)] = 1

    @model_validator(mode="after")
    def _consistent(self) -> ExcitationSettings:
        if not self.f_min_hz < self.f_max_hz:
            raise ValueError(f"f_min_hz ({self.f_min_hz}) must be below f_max_hz ({self.f_max_hz})")
        if self.signal == "prbs" and self.period_s is not None:
            raise ValueError("a PRBS period follows from prbs_order and prbs_divider: remove period_s")
        if self.signal != "prbs" and self.period_s is None:
            raise ValueError(f"signal {self.signal!r} needs period_s")
        if self.periods < 2 and self.realisations < 2:
            raise ValueError("periods: the uncertainty needs at least 2 averaged periods, or realisations > 1")
        if self.realisations > 1 and self.signal != "multisine":
            raise ValueError(f"realisations > 1 needs signal 'multisine' (random phases), not {self.signal!r}")
        if self.input == "load" and self.loop == "closed":
            # the motor's loop then answers the load's excitation: one excited input cannot
            # separate the two torques' effects, the estimate would be the loop's, not the plant's
            raise ValueError("input 'load' needs loop 'open' (or input 'both' in closed loop)")
        return self
# ------------------------------------------------------------- course (issue 7)


class NotchFilter(Strict):
    """Eq. (8) S1: zeros at frequency_hz with depth_damping, poles there with width_damping."""

    type: Literal["notch"]
    frequency_hz: Annotated[float, Field(gt=0, le=1e5)]
    depth_damping: Annotated[float, Field(ge=0, le=10)] = 0.0
    width_damping: Annotated[float, Field(gt=0, le=10)] = 1.0


class BiquadFilter(Strict):
    """Eq. (8) S2 with unity DC gain: zeros (zero_frequency_hz, zero_damping), poles likewise."""

    type: Literal["biquad"]
    zero_frequency_hz: Annotated[float, Field(gt=0, le=1e5)]
    zero_damping: Annotated[float, Field(ge=0, le=10)]
    pole_frequency_hz: Annotated[float, Field(gt=0, le=1e5)]
    pole_damping: Annotated[float, Field(gt=0, le=10)]


CourseFilter = Annotated[Union[LowPass1, LowPass2, NotchFilter, BiquadFilter], Field(discriminator="type")]


class ShaperSpec(Strict):
    """Zero-vibration input shaper of eq. (10) on the reference.

    Without frequency_hz the shaper is designed on the least damped flexible mode of the
    preset's closed loop (runtime.design.loopmodel, the rig's plant or `model`)."""

    type: Literal["zv", "zvd", "ei"]
    frequency_hz: Annotated[float, Field(gt=0, le=1e4)] | None = None
    damping: Annotated[float, Field(ge=0, lt=1)] | None = None  # with frequency_hz
    frequency_error: Annotated[float, Field(gt=-0.9, le=10)] = 0.0  # design at (1 + error) * frequency
    tolerance: Annotated[float, Field(ge=0, lt=1)] = 0.05  # EI: residual vibration allowed at the design point
    model: Annotated[str, Field(min_length=1, max_length=256)] | None = None  # model file, default the rig's plant


class FeedforwardSpec(Strict):
    """Eq. (9): motor torque and motor references from the inverse of the load-side model."""

    type: Literal["model_inverse"]
    model: Annotated[str, Field(min_length=1, max_length=256)] | None = None  # model file, default the rig's plant
    lead_s: Annotated[float, Field(ge=0, le=0.1)] | None = None  # default: delay + lag + dt/2


class DisturbanceObserverSpec(Strict):
    """Motor-side disturbance observer on a rigid nominal inertia (runtime.blocks.dob)."""

    type: Literal["rigid"]
    cutoff_hz: Annotated[float, Field(gt=0, le=1e4)]  # bandwidth of Q
    model: Annotated[str, Field(min_length=1, max_length=256)] | None = None  # default: the rig's plant


class PoleSpec(Strict):
    """A continuous-time pole pair (damping < 1) or a real pole (damping >= 1, at -w)."""

    frequency_hz: Annotated[float, Field(gt=0, le=1e4)]
    damping: Annotated[float, Field(gt=0, le=10)]


class StateFeedbackSpec(Strict):
    """State feedback from the motor encoder alone (runtime.design.statefeedback): LQR weights
    on [twist, w_m - r, w_l - r, integral of w_m - r] and a steady-state Kalman observer.
    Replaces the velocity_pid of the preset, which stays as the baseline (--set state_feedback=null)."""

    type: Literal["lqr", "poles"]  # poles: pole placement at `poles` (6 regulator poles in all)
    q_twist: Annotated[float, Field(ge=0, le=1e12)] = 1e6  # 1/rad^2
    q_velocity: Annotated[float, Field(ge=0, le=1e12)] = 1.0  # s^2/rad^2, each side
    q_integral: Annotated[float, Field(ge=0, le=1e12)] = 1e5  # 1/rad^2
    r_torque: Annotated[float, Field(gt=0, le=1e12)] = 1.0  # 1/(N*m)^2
    observer: Literal["kalman", "reduced"] = "kalman"  # reduced: phi_m used as measured, 6 states estimated
    torque_noise_nm: Annotated[float, Field(gt=0, le=10)] = 0.1  # Kalman: motor-side process noise [N*m]
    load_torque_noise_nm: Annotated[float, Field(ge=0, le=1e3)] = 1.0  # Kalman: load torque random walk [N*m per period]
    measurement_noise_rad: Annotated[float, Field(gt=0, le=1)] = 9.07e-5  # one count / sqrt(12)
    poles: Annotated[list[PoleSpec], Field(max_length=6)] = Field(default_factory=lambda: [
        PoleSpec(frequency_hz=10.0, damping=0.7), PoleSpec(frequency_hz=45.0, damping=0.6),
        PoleSpec(frequency_hz=100.0, damping=1.0), PoleSpec(frequency_hz=200.0, damping=1.0)])
    model: Annotated[str, Field(min_length=1, max_length=256)] | None = None  # default: the rig's plant


class RobustSpec(Strict):
    """Mixed-sensitivity H-infinity or H2 velocity controller on the motor velocity error
    (runtime.design.robust): the weights of W1 (sensitivity), W2 (control effort), the
    load-torque input and the twist. Replaces the velocity_pid of the preset, which stays as
    the baseline (--set robust=null)."""

    type: Literal["hinf", "h2"] = "hinf"
    bandwidth_rad_s: Annotated[float, Field(gt=0, le=2000)] = 30.0  # W1: w_b
    peak_sensitivity: Annotated[float, Field(gt=1, le=10)] = 2.0  # W1: M, the allowed peak of |S|
    low_frequency_error: Annotated[float, Field(gt=0, lt=1)] = 1e-4  # W1: A = |S(0)|
    control_gain_max: Annotated[float, Field(gt=0, le=100)] = 0.3  # W2: allowed |K S| [N*m/(rad/s)]
    control_rolloff_rad_s: Annotated[float, Field(gt=0, le=1e4)] = 200.0  # W2: w_u [rad/s]
    load_torque_nm: Annotated[float, Field(ge=0, le=10)] = 0.1  # scale of the load-torque input [N*m]
    q_twist: Annotated[float, Field(ge=0, le=1e5)] = 10.0  # weight on the shaft twist [1/rad]
    model: Annotated[str, Field(min_length=1, max_length=256)] | None = None  # default: the rig's plant


class IlcSpec(Strict):
    """Iterative learning control over repeated trials inside one run (runtime.blocks.ilc).

    Trial j runs the preset's reference from its own start (time j*(trial_s + rest_s)),
    learning over trial_s; in rest_s the bench stands still under feedback alone, so that
    every trial starts from the same state. The reference must return to its start."""

    type: Literal["pd", "model", "norm_optimal", "basis"]  # the last two: runtime.design.ilc_lifted
    trials: Annotated[int, Field(ge=2, le=500)]
    trial_s: Annotated[float, Field(gt=0, le=60)]
    rest_s: Annotated[float, Field(ge=0, le=60)] = 0.3
    kp: Annotated[float, Field(ge=0, le=1e4)] = 0.0  # PD-type: N*m/rad
    kd: Annotated[float, Field(ge=0, le=1e3)] = 0.0  # PD-type: N*m*s/rad
    lead_samples: Annotated[int, Field(ge=0, le=100)] = 0  # PD-type: error taken this many cycles ahead
    alpha: Annotated[float, Field(gt=0, le=2)] = 1.0  # model-based: share of the inverse step
    q_cutoff_hz: Annotated[float, Field(gt=0, le=1e4)] | None = None  # robustness filter Q
    model: Annotated[str, Field(min_length=1, max_length=256)] | None = None  # model-based: default the rig's plant
    weight: Annotated[float, Field(gt=0, le=1e6)] = 1e-2  # norm_optimal, basis: w on the change of u (relative)
    basis_count: Annotated[int, Field(ge=2, le=10000)] = 50  # basis: Gaussian basis functions over the trial


class RepetitiveSpec(Strict):
    """Repetitive control on the motor velocity error (runtime.blocks.repetitive): plug_in
    (internal model of the whole period, one gain and lead) or harmonic (the period's
    harmonics `orders`, each with the inverse of the loop model's response there)."""

    type: Literal["plug_in", "harmonic"]
    period_s: Annotated[float, Field(gt=0, le=60)]  # the disturbance's period (one revolution at constant speed)
    start_s: NonNegative = 0.0  # begin learning (once the speed is constant)
    gain: Annotated[float, Field(ge=0, le=100)]  # kr [N*m per rad/s]
    lead_samples: Annotated[int, Field(ge=0, le=1000)] = 0  # plug_in
    orders: Annotated[list[Annotated[int, Field(ge=1, le=500)]], Field(max_length=20)] = Field(
        default_factory=lambda: [1, 24, 50])  # harmonic: per period (1 rev: imbalance, ripple, cogging)
    model: Annotated[str, Field(min_length=1, max_length=256)] | None = None  # harmonic: default the rig's plant


class MimoSpec(Strict):
    """Both motors: modal decoupling (runtime.blocks.mimo). The preset's velocity PID then
    drives the rigid body (gains scaled to the whole inertia as they are), and opposite
    torques damp the twist."""

    type: Literal["modal"]
    twist_damping_nm_s_per_rad: Annotated[float, Field(ge=0, le=10)]


class _LessonMetricBase(Strict):
    name: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_]+$")]


class SignalMetric(_LessonMetricBase):
    """A number measured from the recorded signals: `signal` minus `minus` (channel names)
    over [from_s, to_s] (runtime.course.lessons)."""

    type: Literal["mean", "rms", "peak", "vibration_rms", "dominant_frequency", "decay_damping", "natural_frequency",
                  "periodic_rms", "step_bandwidth", "mode_damping"]
    signal: Annotated[str, Field(max_length=64)]
    minus: Annotated[str, Field(max_length=64)] | None = None
    from_s: NonNegative = 0.0
    to_s: Positive | None = None  # default: end of the run
    above_rad_s: NonNegative = 0.0  # vibration, damping, frequency: only above this frequency (high-passed)
    period_s: Positive | None = None  # periodic_rms: the period over which the window is averaged


class GainSweepMetric(_LessonMetricBase):
    """The model's gain sweep: the largest stable velocity kp, or the best flexible-mode damping."""

    type: Literal["largest_stable_gain", "best_damping"]
    kp_max: Annotated[float, Field(gt=0, le=100)] = 2.0


class ClosedLoopMetric(_LessonMetricBase):
    """A closed-loop mode of the model at the preset's gains."""

    type: Literal["closed_loop_damping", "closed_loop_frequency"]
    near_rad_s: Positive | None = None  # the mode nearest this, not the least damped


class ResonanceRatioMetric(_LessonMetricBase):
    """Lab 13: the preset's PI on load inertias of resonance ratio r, eq. (4), in the model
    (the curve over `ratios`, its optimum); with `damping_metric` and `bandwidth_metric`
    (names of this lesson's signal metrics) the optimum is also measured from the runs of
    the preset's flywheel `variants` (runtime.course.variants)."""

    type: Literal["resonance_ratio_table", "resonance_ratio_optimum"]
    ratios: Annotated[list[Annotated[float, Field(gt=1, le=20)]], Field(min_length=1, max_length=40)] = Field(
        default_factory=lambda: [1.3, 1.5, 1.75, 2.0, 2.25, 2.5, 3.0, 3.5, 4.0])
    target_damping: Annotated[float, Field(gt=0, lt=1)] = 0.25  # what every mode must keep
    kp_max: Annotated[float, Field(gt=0, le=100)] = 2.0  # unused since the study runs at the preset's gains
    damping_metric: Annotated[str, Field(max_length=64)] | None = None  # the measured flexible-mode damping
    bandwidth_metric: Annotated[str, Field(max_length=64)] | None = None  # the measured bandwidth


class TrialMetric(_LessonMetricBase):
    """ILC presets: the RMS of `signal` (default error.position_rad) per trial, or first over last."""

    type: Literal["trial_rms", "trial_improvement"]
    signal: Annotated[str, Field(max_length=64)] | None = None


class DesignMetric(_LessonMetricBase):
    """A figure of the preset's own design (state feedback, robust synthesis)."""

    type: Literal["state_feedback_damping", "robust_norm", "robust_sensitivity_peak", "robust_min_damping"]


LessonMetric = Annotated[Union[SignalMetric, GainSweepMetric, ClosedLoopMetric, ResonanceRatioMetric, TrialMetric,
                               DesignMetric], Field(discriminator="type")]
"""One number of the summary's `lesson` section; its `type` decides which fields it may have,
so a field of another kind of metric (a `signal` on a model metric) is refused at load."""

LESSON_TYPES = frozenset(t for m in (SignalMetric, GainSweepMetric, ClosedLoopMetric, ResonanceRatioMetric,
                                     TrialMetric, DesignMetric) for t in m.model_fields["type"].annotation.__args__)


# ------------------------------------------------------------------------ preset

OverrideValue = Union[bool, int, float, str, None]  # what `--set PATH=VALUE` gives: one YAML scalar


class PairedRun(Strict):
    """Another run of the same lesson (issue 14): the preset with `set` applied, the same
    `path: value` overrides `--set` takes (`rig.plant.*` for a simulated rig's plant), run
    right after the main run on the same rig and reported beside it (runtime.paired)."""

    name: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_]+$")]
    set: Annotated[dict[Annotated[str, Field(min_length=1, max_length=200)], OverrideValue],
                   Field(min_length=1, max_length=20)]



class Bounds(Strict):
    min: float
    max: float

    @model_validator(mode="after")
    def _ordered(self) -> Bounds:
        if not self.min <= self.max:
            raise ValueError(f"min ({self.min}) must not exceed max ({self.max})")
        return self


class SafetySettings(Strict):
    """Per-experiment interlock settings; each must lie within the rig's hard limits."""

    torque_limit_nm: Positive | None = None
    overspeed_rad_s: Positive | None = None
    twist_limit_rad: Positive | None = None
    heartbeat_timeout_s: Positive | None = None
    following_error_min_rad: Positive | None = None
    following_error_max_rad: Positive | None = None
    position_min_rad: Annotated[float, Field(ge=-1e6, le=1e6)] | None = None  # soft limits, both axes
    position_max_rad: Annotated[float, Field(ge=-1e6, le=1e6)] | None = None

    @model_validator(mode="after")
    def _soft_limits_ordered(self) -> SafetySettings:
        low, high = self.position_min_rad, self.position_max_rad
        if low is not None and high is not None and not low < high:
            raise ValueError(f"position_min_rad ({low}) must be below position_max_rad ({high})")
        return self


class MetricsSettings(Strict):
    """Window over which the step metrics are judged, and the settling band."""

    from_s: NonNegative = 0.0
    to_s: Positive | None = None  # default: end of the run
    settle_band: Annotated[float, Field(gt=0, lt=1)] = 0.02  # share of the step size


class Preset(Strict):
    """One experiment: which rig, which chain, which reference, what may be tuned."""

    name: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")]
    description: Annotated[str, Field(min_length=1, max_length=200)]
    rig: Annotated[str, Field(min_length=1, max_length=256)]
    kind: Literal["velocity", "position", "identify"]  # what the reference commands, on the motor side
    duration_s: Annotated[float, Field(gt=0, le=3600)]
    reference: Reference
    load_torque: Reference | None = None  # second motor's torque [N*m], the disturbance
    controller: Controller
    tunable: dict[str, Bounds] = Field(default_factory=dict)
    safety: SafetySettings = Field(default_factory=SafetySettings)
    metrics: MetricsSettings = Field(default_factory=MetricsSettings)
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] | None = None  # overrides the rig's sim seed
    allow_console_loss: bool = False  # may run on with on_console_loss: continue
    on_console_detach: Literal["safe_stop", "continue"] | None = None  # None: the rig's policy
    excitation: ExcitationSettings | None = None  # kind 'identify' only (runtime/ident)
    prefilter: CourseFilter | None = None  # on the reference (value, rate and accel alike)
    measurement_filter: CourseFilter | None = None  # on the fed-back velocity, after feedback_filter
    control_filter: CourseFilter | None = None  # on the torque command, after torque_filter
    shaper: ShaperSpec | None = None  # eq. (10) on the reference
    feedforward: FeedforwardSpec | None = None  # eq. (9); the reference is then the load's motion
    lesson: Annotated[list[LessonMetric], Field(max_length=50)] = Field(default_factory=list)
    disturbance_observer: DisturbanceObserverSpec | None = None  # compensates the estimated load torque
    state_feedback: StateFeedbackSpec | None = None  # replaces the velocity PID (kind velocity)
    ilc: IlcSpec | None = None  # iterative learning over repeated trials (kind position)
    repetitive: RepetitiveSpec | None = None  # against periodic disturbances (kind velocity)
    mimo: MimoSpec | None = None  # both motors control both sides of the shaft (kind velocity)
    robust: RobustSpec | None = None  # H-infinity / H2 in the place of the velocity PID (kind velocity)
    baseline: PairedRun | None = None  # the other side of the lesson's comparison, run after it
    variants: Annotated[list[PairedRun], Field(max_length=12)] = Field(default_factory=list)  # e.g. flywheels

    @model_validator(mode="after")
    def _resonance_metrics_named(self) -> Preset:
        names = {m.name for m in self.lesson}
        for n, metric in enumerate(self.lesson):
            for field in ("damping_metric", "bandwidth_metric"):
                wanted = getattr(metric, field, None)
                if wanted is not None and wanted not in names:
                    raise ValueError(f"lesson.{n}.{field}: {wanted!r} is not a metric of this lesson; "
                                     f"allowed: {', '.join(sorted(names))}")
        return self

    @model_validator(mode="after")
    def _paired_names_distinct(self) -> Preset:
        names = [side.name for side in ([self.baseline] if self.baseline else []) + self.variants]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"baseline and variants: the name {twice[0]!r} is used twice; allowed: distinct names")
        return self

    @model_validator(mode="after")
    def _kind_matches_controller(self) -> Preset:
        if self.kind == "position" and self.controller.type != "cascade":
            raise ValueError("kind 'position' needs controller type 'cascade'")
        if self.kind == "velocity" and self.controller.type != "velocity_pid":
            raise ValueError("kind 'velocity' needs controller type 'velocity_pid'")
        if self.kind == "identify" and (self.controller.type != "velocity_pid" or self.excitation is None):
            raise ValueError("kind 'identify' needs controller type 'velocity_pid' and an 'excitation' section")
        if self.kind != "identify" and self.excitation is not None:
            raise ValueError("an 'excitation' section needs kind 'identify'")
        return self


REPLACING_SECTIONS = ("state_feedback", "mimo", "robust")
"""The sections that run in the place of the controller's velocity PID (runtime/experiment.py)."""


def unused_settings(preset: Preset) -> list[str]:
    """What a preset sets that does not act in its own run, one line per field: not a
    problem (a baseline without the section runs it), but a student who tunes it would
    otherwise see nothing change (`motionbench check`, the console's preset detail)."""
    notes = []
    for section in REPLACING_SECTIONS:
        if getattr(preset, section) is None:
            continue
        for field in ("feedback_filter", "torque_filter"):
            if getattr(preset.controller, field) is not None:
                notes.append(f"controller.{field} acts only with {section}: null (a baseline): "
                             f"{section} replaces the velocity PID and its filters")
    return notes


def console_detach_policy(preset: Preset | None, rig: Rig) -> str:
    """What a console does when its tmux/screen session loses its last client: the
    experiment's `on_console_detach` if it sets one, else the rig's ("safe_stop" by default).
    "continue" suits a long run the operator leaves on purpose (detach, come back later);
    the console's heartbeat still stops if the console or its multiplexer dies."""
    if preset is not None and preset.on_console_detach is not None:
        return preset.on_console_detach
    return rig.on_console_detach
