"""The safety supervisor: always the last writer of both torque commands.

It owns the run state of the loop (idle, running, stopping, tripped), clamps the
torque, watches the first layer of interlocks (torque saturation, overspeed of each
axis, shaft twist, E-stop, console heartbeat) and brakes the bench on a safe stop.

The latch follows LinuxCNC's `estop_latch`: a trip is kept, with its first fault,
until an explicit reset arrives at standstill with the cause gone. Safe stop is
SS1-like: both axes brake on a velocity ramp, then torque off below the standstill
speed or after a time limit.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from runtime.safety.interlocks import Interlocks, error_code_words
from runtime.safety.limits import EffectiveLimits  # noqa: F401 - imported from here by the loop, server and tests

# run states, also recorded as the channel `safety.state`
IDLE = 0  # torque off, nothing latched
RUNNING = 1  # an experiment writes the torques
STOPPING = 2  # a normal stop: braking, not latched
TRIPPED = 3  # latched: braking, then torque off until reset
STATE_NAMES = {IDLE: "idle", RUNNING: "running", STOPPING: "stopping", TRIPPED: "tripped"}
# trips whose reaction is torque off at once: braking needs the data exchange that failed
TORQUE_OFF_TRIPS = frozenset({"bus_frame_loss", "non_finite_sensor"})
_NO_TORQUE = (0.0, 0.0)

# brake-ramp monitoring (SafeStop.speeding_up): an axis is "speeding up" once it is faster than
# at the start of braking by this share plus this many standstill speeds (encoder noise, a
# brake's first overshoot stay below it)
RAMP_SPEED_SHARE = 1.05  # of the axis' speed when braking began, dimensionless
RAMP_MARGIN_STANDSTILLS = 5.0  # in multiples of limits.standstill_rad_s
STANDSTILL_DWELL_S = 0.1  # keep braking this long at standstill, so the bench is at rest, not coasting
ONE_BODY_TWIST_LIMITS = 2.0  # a measured twist within this many twist limits: the encoders agree
MAX_CONSEQUENTIAL_TRIPS = 32  # later faults kept beside the first one of a latch (bounded: no growth)


@dataclass(frozen=True, slots=True)
class Trip:
    """One interlock firing: what, how far over its threshold, and when."""

    interlock: str
    value: float
    threshold: float
    time_s: float
    cycle: int

    def describe(self) -> str:
        if self.interlock.startswith("drive_fault"):
            return (f"{self.interlock}: {error_code_words(int(self.value))} "
                    f"at t={self.time_s:.3f} s (cycle {self.cycle})")
        if self.interlock == "console_heartbeat":  # value: seconds since the last heartbeat
            return (f"{self.interlock}: operator link silent for {self.value:.2f} s (limit {self.threshold:.2f} s) "
                    f"at t={self.time_s:.3f} s (cycle {self.cycle})")
        if self.interlock == "estop":  # value 1 over threshold 0 is the latch's bookkeeping, not the operator's words
            return f"estop: E-stop pressed at t={self.time_s:.3f} s (cycle {self.cycle})"
        if self.interlock.startswith("non_finite"):
            return f"{self.interlock}: a value is {self.value} at t={self.time_s:.3f} s (cycle {self.cycle})"
        return (f"{self.interlock}: {self.value:.4g} beyond {self.threshold:.4g} "
                f"at t={self.time_s:.3f} s (cycle {self.cycle})")

    def record(self) -> dict[str, Any]:
        """The trip as the run's info, the summary and the recording's trip event carry it:
        its fields and `text`, its description in words (a drive fault's code as
        "0x8250 RPDO timeout"), so that no reader needs this module to show it."""
        return {**asdict(self), "text": self.describe()}


def describe_trip(record: dict[str, Any]) -> str:
    """`Trip.describe` of a trip's record (`Trip.record`, or the fields alone)."""
    fields = ("interlock", "value", "threshold", "time_s", "cycle")
    return Trip(**{name: record[name] for name in fields}).describe()


@dataclass
class SafeStop:
    """Braking of both axes along velocity ramps towards zero (SS1-like)."""

    limits: EffectiveLimits
    dt_s: float
    motor_ramp_rad_s: float = 0.0
    load_ramp_rad_s: float = 0.0
    elapsed_s: float = 0.0

    still_s: float = 0.0  # how long both axes have been below the standstill speed
    dwell_s: float = STANDSTILL_DWELL_S

    motor_start_rad_s: float = 0.0
    load_start_rad_s: float = 0.0

    def begin(self, motor_velocity_rad_s: float, load_velocity_rad_s: float) -> None:
        self.motor_ramp_rad_s = motor_velocity_rad_s
        self.load_ramp_rad_s = load_velocity_rad_s
        self.motor_start_rad_s, self.load_start_rad_s = abs(motor_velocity_rad_s), abs(load_velocity_rad_s)
        self.elapsed_s = self.still_s = 0.0

    def speeding_up(self, motor_velocity_rad_s: float, load_velocity_rad_s: float, dead_axis: int = 0) -> bool:
        """Brake-ramp monitoring (SS1 with SBR): an axis faster than when braking began,
        beyond a margin, means the brake drives it (a wrong encoder sign, a delay that
        makes the brake loop oscillate): then torque off at once instead of braking on."""
        margin_rad_s = RAMP_MARGIN_STANDSTILLS * self.limits.standstill_rad_s
        motor_fast = (dead_axis != 1
                      and abs(motor_velocity_rad_s) > self.motor_start_rad_s * RAMP_SPEED_SHARE + margin_rad_s)
        load_fast = (dead_axis != 2
                     and abs(load_velocity_rad_s) > self.load_start_rad_s * RAMP_SPEED_SHARE + margin_rad_s)
        return motor_fast or load_fast

    def ramp_limit_rad_s(self) -> float:
        """The speed above which `speeding_up` fires, for the faster-starting axis."""
        return (max(self.motor_start_rad_s, self.load_start_rad_s) * RAMP_SPEED_SHARE
                + RAMP_MARGIN_STANDSTILLS * self.limits.standstill_rad_s)

    def torques(self, motor_velocity_rad_s: float, load_velocity_rad_s: float) -> tuple[float, float]:
        step = self.limits.safe_stop_decel_rad_s2 * self.dt_s
        self.motor_ramp_rad_s = _towards_zero(self.motor_ramp_rad_s, step)
        self.load_ramp_rad_s = _towards_zero(self.load_ramp_rad_s, step)
        self.elapsed_s += self.dt_s
        gain = self.limits.safe_stop_gain_nm_s_per_rad
        return (gain * (self.motor_ramp_rad_s - motor_velocity_rad_s),
                gain * (self.load_ramp_rad_s - load_velocity_rad_s))

    def done(self, motor_velocity_rad_s: float, load_velocity_rad_s: float) -> bool:
        still = self.limits.standstill_rad_s
        at_rest = abs(motor_velocity_rad_s) < still and abs(load_velocity_rad_s) < still
        ramps_done = self.motor_ramp_rad_s == 0.0 and self.load_ramp_rad_s == 0.0
        self.still_s = self.still_s + self.dt_s if at_rest and ramps_done else 0.0
        return self.still_s >= self.dwell_s or self.elapsed_s >= self.limits.safe_stop_timeout_s


def _soft_limit_refusal(interlocks: Interlocks, motor_position_rad: float, load_position_rad: float) -> str | None:
    soft = interlocks.soft
    for axis, position in (("motor", motor_position_rad), ("load", load_position_rad)):
        if soft.outside(position):
            return (f"{axis} position {position:.4g} rad is outside the soft limits "
                    f"[{soft.min_rad}, {soft.max_rad}] rad; move it inside first")
    return None


def _towards_zero(value: float, step: float) -> float:
    if value > step:
        return value - step
    if value < -step:
        return value + step
    return 0.0


@dataclass
class Supervisor:
    """Run state, interlocks and the latch. `apply` is called once per cycle."""

    limits: EffectiveLimits
    dt_s: float
    state: int = IDLE
    torque_on: bool = False  # False: the backend must be disabled (torque off)
    first_trip: Trip | None = None
    consequential: list[Trip] = field(default_factory=list)  # later faults of the same trip
    saturated_cycles: int = 0  # consecutive cycles at the torque limit
    pending_trip: Trip | None = None  # set by trip(), consumed by the next apply()
    dead_axis: int = 0  # 1 motor, 2 load: a faulted drive whose torque stays zero while braking
    hold: bool = False  # a lost bus frame: write the previous cycle's torques again
    stopped_at_rest: bool = False  # the last safe stop ended at standstill (not by its time limit)
    _stop: SafeStop = field(init=False)
    interlocks: Interlocks = field(init=False)
    _held: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        self._stop = SafeStop(self.limits, self.dt_s)
        self.interlocks = Interlocks(self.limits, self.dt_s)

    # -- commands (between cycles) -------------------------------------------

    def start_refusal(self) -> str | None:
        """Why no experiment may start now (tripped, or not idle), or None; changes nothing."""
        if self.state == TRIPPED:
            return f"tripped ({self.first_trip.describe() if self.first_trip else 'unknown'}); reset first"
        if self.state != IDLE:
            return f"cannot start while {STATE_NAMES[self.state]}"
        return None

    def arm_with(self, limits: EffectiveLimits, motor_position_rad: float,
                 load_position_rad: float) -> str | None:
        """Enter RUNNING under an accepted experiment's `limits`; returns a refusal reason
        (and changes nothing: limits, interlocks and state stay as they were) or None.

        The new limits and their SafeStop/Interlocks are checked (soft limits) before they
        replace the old ones, so that a refused start never loosens a running experiment."""
        refusal = self.start_refusal()
        if refusal:
            return refusal
        candidate = Interlocks(limits, self.dt_s)
        outside = _soft_limit_refusal(candidate, motor_position_rad, load_position_rad)
        if outside:
            return outside
        self.limits, self.interlocks, self._stop = limits, candidate, SafeStop(limits, self.dt_s)
        return self.arm()

    def abort(self) -> None:
        """Torque off at once (STO-like); a latched trip stays latched."""
        if self.state != TRIPPED:
            self.state = IDLE
        self.torque_on = False

    def arm(self) -> str | None:
        """Enter RUNNING for a new experiment; returns a refusal reason or None."""
        if self.state == TRIPPED:
            return f"tripped ({self.first_trip.describe() if self.first_trip else 'unknown'}); reset first"
        if self.state != IDLE:
            return f"cannot start while {STATE_NAMES[self.state]}"
        self.state, self.torque_on, self.saturated_cycles = RUNNING, True, 0
        self.dead_axis, self.hold, self._held = 0, False, (0.0, 0.0)
        self.stopped_at_rest = False
        return None

    def enable_refusal(self, motor_position_rad: float, load_position_rad: float) -> str | None:
        """Why an experiment may not start from here (outside the soft limits), or None."""
        return _soft_limit_refusal(self.interlocks, motor_position_rad, load_position_rad)

    def restart(self, sensors: Any, *, judge_following: bool = True, judge_oscillation: bool = True) -> None:
        """A new run: the second layer's histories start from the measured state
        (the flags: `Interlocks.restart`)."""
        self.interlocks.restart(sensors, judge_following=judge_following, judge_oscillation=judge_oscillation)

    def watch(self, cycle: int, time_s: float, sensors: Any, twist_rad: float, gap_s: float | None,
              is_position: bool, row: Any) -> None:
        """The second layer of interlocks on this cycle's measurements (call before
        `apply`); `gap_s` is the wall-clock time since the previous cycle, None when the
        loop runs as fast as possible; `row` holds the chain's signals of this cycle."""
        state = self.state
        if state == IDLE:
            return
        found = self.interlocks.check(sensors, twist_rad, gap_s, state == RUNNING, is_position, row)
        self.hold = not sensors.bus_ok
        if found is not None:
            name, value, threshold = found
            if name.startswith("drive_fault") and not self.dead_axis:
                self.dead_axis = 1 if name.endswith("motor") else 2
            self.trip(name, value, threshold, time_s, cycle)

    def request_stop(self, motor_velocity_rad_s: float, load_velocity_rad_s: float) -> None:
        """A normal stop: brake to standstill without latching."""
        if self.state == RUNNING:
            self.state = STOPPING
            self._stop.begin(motor_velocity_rad_s, load_velocity_rad_s)

    def trip(self, interlock: str, value: float, threshold: float, time_s: float, cycle: int) -> Trip:
        """Latch a trip from outside the interlock checks (E-stop, heartbeat loss)."""
        trip = Trip(interlock, value, threshold, time_s, cycle)
        if self.state == IDLE:  # at rest apply() checks nothing: latch now (torque is off already),
            self._latch(trip, 0.0, 0.0)  # so an E-stop at rest shows, and needs a reset, at once
            return trip
        self.pending_trip = self.pending_trip or trip
        return trip

    def reset_refusal(self, motor_velocity_rad_s: float, load_velocity_rad_s: float,
                      twist_rad: float, causes_present: list[str]) -> str | None:
        """Why a reset is refused now, or None if it may go ahead."""
        if self.state != TRIPPED:
            return f"nothing to reset (state {STATE_NAMES[self.state]})"
        if self.torque_on:
            return "still braking; wait for standstill"
        still = self.limits.standstill_rad_s
        if abs(motor_velocity_rad_s) >= still or abs(load_velocity_rad_s) >= still:
            return (f"not at standstill (motor {motor_velocity_rad_s:.2f} rad/s, "
                    f"load {load_velocity_rad_s:.2f} rad/s; below {still} rad/s needed)")
        if abs(twist_rad) > self.limits.twist_limit_rad:
            causes_present = [*causes_present, f"shaft twist {twist_rad:.4f} rad"]
        if causes_present:
            return "cause still present: " + ", ".join(causes_present)
        return None

    def reset(self) -> None:
        """Clear the latch (call only when reset_refusal() returned None)."""
        self.state, self.torque_on = IDLE, False
        self.first_trip, self.consequential, self.pending_trip = None, [], None
        self.dead_axis, self.hold = 0, False

    # -- the cycle --------------------------------------------------------------

    def apply(self, cycle: int, time_s: float, motor_velocity_rad_s: float, load_velocity_rad_s: float,
              twist_rad: float, motor_torque_nm: float, load_torque_nm: float) -> tuple[float, float]:
        """Check the interlocks on this cycle's measurements and return the torques
        to write. Returns (0, 0) whenever torque is off.

        Written flat on purpose (as `Pid.update`): it runs every cycle, and the running
        path with nothing wrong is comparisons only, no call and no allocation beyond
        the returned pair (what happens once something is wrong are methods). `x - x`
        is 0.0 for every finite x and NaN for NaN or an infinity, so one subtraction
        tests a sum of values for finiteness."""
        state = self.state
        if state == IDLE:
            return _NO_TORQUE
        w_m, w_l = motor_velocity_rad_s, load_velocity_rad_s
        measured = w_m + w_l + twist_rad
        if measured - measured:  # a non-finite measurement: nothing to brake on, torque off
            return self._non_finite(cycle, time_s, "non_finite_sensor", (w_m, w_l, twist_rad))
        lim = self.limits
        trip = self.pending_trip
        if trip is None:
            over, twist_limit = lim.overspeed_rad_s, lim.twist_limit_rad
            if w_m > over or w_m < -over:
                trip = Trip("overspeed_motor", w_m, over, time_s, cycle)
            elif w_l > over or w_l < -over:
                trip = Trip("overspeed_load", w_l, over, time_s, cycle)
            elif twist_rad > twist_limit or twist_rad < -twist_limit:
                trip = Trip("shaft_twist", twist_rad, twist_limit, time_s, cycle)
            elif state == RUNNING:  # the requests of the experiment: finite, not saturated too long
                requested, limit = motor_torque_nm + load_torque_nm, lim.torque_limit_nm
                if requested - requested:  # NaN or infinity from the chain: brake on the measurements
                    trip = self._non_finite_command(cycle, time_s, motor_torque_nm, load_torque_nm)
                elif (motor_torque_nm >= limit or motor_torque_nm <= -limit
                      or load_torque_nm >= limit or load_torque_nm <= -limit):
                    trip = self._saturating(cycle, time_s)
                else:
                    self.saturated_cycles = 0
        if trip is not None:
            self._latch(trip, w_m, w_l)
            state = self.state
        if state == RUNNING:
            if not self.hold:
                limit = lim.torque_limit_nm
                tau_m = limit if motor_torque_nm > limit else -limit if motor_torque_nm < -limit else motor_torque_nm
                tau_l = limit if load_torque_nm > limit else -limit if load_torque_nm < -limit else load_torque_nm
                self._held = (tau_m, tau_l)
            return self._held
        if self.torque_on and self._stop.speeding_up(w_m, w_l, self.dead_axis):
            self._ramp_violated(cycle, time_s, w_m, w_l, twist_rad)  # the brake is not stopping the bench
        return self._brake(w_m, w_l)

    def _saturating(self, cycle: int, time_s: float) -> Trip | None:
        """A command sits at the torque limit this cycle: trip once that lasted too long."""
        self.saturated_cycles += 1
        if self.saturated_cycles > round(self.limits.torque_saturation_trip_s / self.dt_s):
            return Trip("torque_saturation", self.saturated_cycles * self.dt_s,
                        self.limits.torque_saturation_trip_s, time_s, cycle)
        return None

    @staticmethod
    def _non_finite_command(cycle: int, time_s: float, tau_m: float, tau_l: float) -> Trip:
        return Trip("non_finite_command", tau_m if tau_m - tau_m else tau_l, 0.0, time_s, cycle)

    def _non_finite(self, cycle: int, time_s: float, interlock: str, values: tuple[float, ...]) -> tuple[float, float]:
        """Latch `interlock` on the first non-finite of `values` and cut the torque at once,
        in any state: a brake would act on NaN (safe stop needs finite speeds)."""
        value = next(v for v in values if v - v)
        if self.pending_trip is not None:  # found earlier this cycle: it stays the first fault
            self._latch(self.pending_trip, 0.0, 0.0)
        self._latch(Trip(interlock, value, 0.0, time_s, cycle), 0.0, 0.0)
        self.torque_on = False
        return _NO_TORQUE

    def _latch(self, trip: Trip, w_m: float, w_l: float) -> None:
        self.pending_trip = None
        if self.state == TRIPPED:
            # a fault that keeps firing is one fault: keep each interlock once, first time seen
            seen = trip.interlock == self.first_trip.interlock if self.first_trip else False
            seen = seen or any(t.interlock == trip.interlock for t in self.consequential)
            if len(self.consequential) < MAX_CONSEQUENTIAL_TRIPS and not seen:
                self.consequential.append(trip)
            return
        self.first_trip = trip
        self.state = TRIPPED
        if trip.interlock in TORQUE_OFF_TRIPS:
            self.torque_on = False
        if self.torque_on:
            self._stop.begin(w_m, w_l)

    def _ramp_violated(self, cycle: int, time_s: float, w_m: float, w_l: float, twist_rad: float) -> None:
        """An axis got faster than when braking began (SBR). Encoders that disagree (a
        measured twist the shaft cannot hold: a wrong sign, a frozen axis), or a bench past
        overspeed, mean the brake may be what drives it: torque off now (`safe_stop_ramp`).
        Encoders that agree mean the bench moves as one body and speeds up against the
        brake: a torque from outside the drives overpowers it, and torque off would set the
        bench free to run away: braking goes on (`safe_stop_overpowered`) to its time limit."""
        speed = max(abs(w_m), abs(w_l))
        one_body = abs(twist_rad) <= ONE_BODY_TWIST_LIMITS * self.limits.twist_limit_rad and speed <= self.limits.overspeed_rad_s
        name = "safe_stop_overpowered" if one_body else "safe_stop_ramp"
        self._latch(Trip(name, speed, self._stop.ramp_limit_rad_s(), time_s, cycle), w_m, w_l)
        if not one_body:
            self.torque_on = False

    def _clamp(self, torque_nm: float) -> float:
        limit = self.limits.torque_limit_nm
        return limit if torque_nm > limit else -limit if torque_nm < -limit else torque_nm

    def _brake(self, w_m: float, w_l: float) -> tuple[float, float]:
        if not self.torque_on:
            return 0.0, 0.0
        if self._stop.done(w_m, w_l):
            self.torque_on = False
            self.stopped_at_rest = self._stop.still_s >= self._stop.dwell_s
            if self.state == STOPPING:
                self.state = IDLE
            return 0.0, 0.0
        tau_m, tau_l = self._stop.torques(w_m, w_l)
        if self.dead_axis:  # the faulted drive is off; only the other axis brakes
            return (0.0, self._clamp(tau_l)) if self.dead_axis == 1 else (self._clamp(tau_m), 0.0)
        return self._clamp(tau_m), self._clamp(tau_l)
