"""The second layer of interlocks: the rows of DESIGN section 7 beyond clamp, overspeed
and twist (those stay in `supervisor.Supervisor.apply`).

Each interlock is a small object with explicit state and an explicit period `dt_s`,
checked once per cycle. A check returns None, or a `Finding` (interlock name, value,
threshold) that the supervisor turns into a latched `Trip`; nothing here allocates on
a cycle without a finding.

Two groups, checked by one `Interlocks.check` per cycle, because they mean different
things while the bench brakes:

- the equipment's (every state but idle): encoder plausibility, loop timing, EtherCAT
  working counter, drive fault bit, a non-finite torque actual. These are faults of
  the equipment; during a safe stop they become consequential faults.
- the experiment's (only while an experiment writes the torques): following error,
  position soft limits (predicted stopping point), oscillation. These judge the
  experiment; once it stopped writing they have nothing to judge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from runtime import channels as ch
from runtime.backends.cia402 import error_text

if TYPE_CHECKING:
    from runtime.safety.supervisor import EffectiveLimits

Finding = tuple[str, float, float]  # (interlock, value, threshold)


# The 0x603F error code in words, for the operator ("0x2310 overcurrent"): one table
# for every backend, kept with the CiA 402 logic.
error_code_words = error_text


@dataclass
class EncoderPlausibility:
    """A position step in one cycle larger than the axis can physically move (DESIGN 7).

    The bound is `encoder_max_step_rad`: by default twice the distance covered in one
    period at the overspeed limit, since the axis cannot go faster without tripping.
    """

    max_step_rad: float
    motor_previous_rad: float = 0.0
    load_previous_rad: float = 0.0

    def restart(self, motor_rad: float, load_rad: float) -> None:
        self.motor_previous_rad, self.load_previous_rad = motor_rad, load_rad

    def check(self, motor_rad: float, load_rad: float) -> Finding | None:
        motor_step = motor_rad - self.motor_previous_rad
        load_step = load_rad - self.load_previous_rad
        self.motor_previous_rad, self.load_previous_rad = motor_rad, load_rad
        if abs(motor_step) > self.max_step_rad:
            return "encoder_jump_motor", motor_step, self.max_step_rad
        if abs(load_step) > self.max_step_rad:
            return "encoder_jump_load", load_step, self.max_step_rad
        return None


@dataclass
class LoopTiming:
    """Overruns (a period longer than 1.5 T) counted in a row, and one long gap (a stall)."""

    period_s: float
    overrun_trip_count: int
    stall_trip_s: float
    in_a_row: int = 0

    def check(self, gap_s: float) -> Finding | None:
        if gap_s > self.stall_trip_s:
            return "loop_stall", gap_s, self.stall_trip_s
        self.in_a_row = self.in_a_row + 1 if gap_s > 1.5 * self.period_s else 0
        if self.in_a_row >= self.overrun_trip_count:
            return "loop_overrun", float(self.in_a_row), float(self.overrun_trip_count)
        return None


@dataclass
class BusHealth:
    """EtherCAT working counter / frame loss: one miss holds the torques, N in a row trip."""

    trip_count: int
    misses: int = 0

    def check(self, bus_ok: bool) -> Finding | None:
        self.misses = 0 if bus_ok else self.misses + 1
        if self.misses >= self.trip_count:
            return "bus_frame_loss", float(self.misses), float(self.trip_count)
        return None


def drive_fault(motor_code: int, load_code: int) -> Finding | None:
    """A drive reports a fault (0x6041 bit 3) with its 0x603F code: the value is the code."""
    if motor_code:
        return "drive_fault_motor", float(motor_code), 0.0
    if load_code:
        return "drive_fault_load", float(load_code), 0.0
    return None


@dataclass
class FollowingError:
    """LinuxCNC-style speed-dependent window on the motor-side following error.

    window = max(min_rad, max_rad * |speed command| / overspeed), as LinuxCNC's
    MIN_FERROR / FERROR. A position experiment judges its position error; a velocity
    experiment judges the position it fell behind over the last `LAG_WINDOW_S`: its
    velocity error integrated with that leak. A plain integral would not do: it equals
    the PI integrator's state, which holds a steady friction or load torque forever
    (a low-gain identification loop at 20 rad/s holds about 1 rad), although the loop
    follows perfectly; a runaway still grows the leaky integral within a few cycles.
    """

    LAG_WINDOW_S = 0.25

    min_rad: float
    max_rad: float
    top_speed_rad_s: float
    dt_s: float
    integrated_rad: float = 0.0

    def __post_init__(self) -> None:
        self._leak = math.exp(-self.dt_s / self.LAG_WINDOW_S)

    def restart(self) -> None:
        self.integrated_rad = 0.0

    def check(self, is_position: bool, row: Any) -> Finding | None:
        if is_position:
            error = row[ch.ERR_POS]
        else:
            self.integrated_rad = self._leak * self.integrated_rad + row[ch.ERR_VEL] * self.dt_s
            error = self.integrated_rad
        window = self.max_rad * abs(row[ch.CTRL_VREF]) / self.top_speed_rad_s
        window = window if window > self.min_rad else self.min_rad
        if abs(error) > window:
            return "following_error", error, window
        return None


@dataclass
class SoftLimits:
    """Position soft limits on both axes, judged on the predicted stopping point
    phi + w*|w| / (2 * safe-stop deceleration), so that braking ends inside them."""

    min_rad: float | None
    max_rad: float | None
    decel_rad_s2: float

    def outside(self, position_rad: float) -> bool:
        return ((self.min_rad is not None and position_rad < self.min_rad)
                or (self.max_rad is not None and position_rad > self.max_rad))

    @property
    def enabled(self) -> bool:
        return self.min_rad is not None or self.max_rad is not None

    def check(self, motor_rad: float, motor_rad_s: float, load_rad: float, load_rad_s: float) -> Finding | None:
        return self._axis("motor", motor_rad, motor_rad_s) or self._axis("load", load_rad, load_rad_s)

    def _axis(self, axis: str, position_rad: float, velocity_rad_s: float) -> Finding | None:
        stop_at = position_rad + velocity_rad_s * abs(velocity_rad_s) / (2.0 * self.decel_rad_s2)
        if not self.outside(stop_at):
            return None
        limit = self.max_rad if self.max_rad is not None and stop_at > self.max_rad else self.min_rad
        return f"position_soft_limit_{axis}", stop_at, float(limit)


@dataclass
class Oscillation:
    """A growing twist envelope, or torque sign chatter, judged over fixed windows.

    Envelope: the peak |twist| of each window; `growing_windows` windows in a row each
    `growth` times the previous one, with a peak above `floor_rad`, trip. Chatter: the
    torque request changes sign (beyond a floor) `sign_changes` times in one window.
    """

    window_cycles: int
    growth: float
    growing_windows: int
    floor_rad: float
    sign_changes: int
    torque_floor_nm: float
    count: int = 0
    peak_rad: float = 0.0
    previous_peak_rad: float = 0.0
    growing: int = 0
    changes: int = 0
    last_sign: int = 0

    def restart(self) -> None:
        self.count = self.growing = self.changes = self.last_sign = 0
        self.peak_rad = self.previous_peak_rad = 0.0

    def check(self, twist_rad: float, torque_nm: float) -> Finding | None:
        magnitude = abs(twist_rad)
        if magnitude > self.peak_rad:
            self.peak_rad = magnitude
        if torque_nm > self.torque_floor_nm or torque_nm < -self.torque_floor_nm:
            sign = 1 if torque_nm > 0 else -1
            if sign != self.last_sign and self.last_sign != 0:
                self.changes += 1
            self.last_sign = sign
        self.count += 1
        return self._window_end() if self.count >= self.window_cycles else None

    def _window_end(self) -> Finding | None:
        peak, previous, changes = self.peak_rad, self.previous_peak_rad, self.changes
        grew = peak > self.floor_rad and peak > self.growth * previous
        self.growing = self.growing + 1 if grew else 0
        self.previous_peak_rad, self.peak_rad, self.count, self.changes = peak, 0.0, 0, 0
        if self.growing >= self.growing_windows:
            return "oscillation_twist", peak, self.growth * previous
        if changes >= self.sign_changes:
            return "oscillation_chatter", float(changes), float(self.sign_changes)
        return None


class Interlocks:
    """The second layer, built from the effective limits; owned by the supervisor."""

    def __init__(self, lim: EffectiveLimits, dt_s: float) -> None:
        max_step = lim.encoder_max_step_rad or 2.0 * lim.overspeed_rad_s * dt_s
        self.encoder = EncoderPlausibility(max_step)
        self.timing = LoopTiming(dt_s, lim.overrun_trip_count, lim.stall_trip_s)
        self.bus = BusHealth(lim.bus_miss_trip_count)
        self.following = FollowingError(lim.following_error_min_rad, lim.following_error_max_rad,
                                        lim.overspeed_rad_s, dt_s)
        self.soft = SoftLimits(lim.position_min_rad, lim.position_max_rad, lim.safe_stop_decel_rad_s2)
        self.soft_on = self.soft.enabled  # off unless set (DESIGN 7): not even a call per cycle
        self.judge_following = self.judge_oscillation = True
        window = max(2, round(lim.oscillation_window_s / dt_s))
        self.oscillation = Oscillation(window, lim.oscillation_growth, lim.oscillation_growing_windows,
                                       lim.oscillation_floor_rad, lim.chatter_sign_changes,
                                       lim.chatter_floor_share * lim.torque_limit_nm)

    def restart(self, s: Any, *, judge_following: bool = True, judge_oscillation: bool = True) -> None:
        """A new run: every history starts from the measured state.

        An identification run switches off what judges the control and not the bench:
        open loop has no reference to follow, and an excitation shakes the flexible mode
        on purpose (the twist limit, overspeed and the torque limit still hold).
        """
        self.encoder.restart(s.motor_position_rad, s.load_position_rad)
        self.timing.in_a_row = self.bus.misses = 0
        self.following.restart()
        self.oscillation.restart()
        self.judge_following, self.judge_oscillation = judge_following, judge_oscillation

    def check(self, s: Any, twist_rad: float, gap_s: float | None, running: bool, is_position: bool,
              row: Any) -> Finding | None:
        """Both groups on this cycle (the module docstring): the equipment's always, the
        experiment's only while `running`. Once per cycle: the healthy path is a few
        comparisons and the three calls of the checks that keep a history."""
        if s.drive_fault_code or s.load_drive_fault_code:
            return drive_fault(s.drive_fault_code, s.load_drive_fault_code)
        if not s.bus_ok:  # a lost frame carries no new positions to judge
            return self.bus.check(False)
        self.bus.misses = 0
        actual = s.motor_torque_nm + s.load_torque_nm  # x - x: NaN for NaN or an infinity
        if actual - actual:  # positions and speeds: Supervisor.apply (through the twist)
            return "non_finite_sensor", actual, 0.0
        found = self.encoder.check(s.motor_position_rad, s.load_position_rad)
        if found is None and gap_s is not None:
            found = self.timing.check(gap_s)
        if found is not None or not running:
            return found
        if self.judge_following:
            found = self.following.check(is_position, row)
        if found is None and self.judge_oscillation:
            found = self.oscillation.check(twist_rad, row[ch.CTRL_OUT])
        if found is None and self.soft_on:
            found = self.soft.check(s.motor_position_rad, s.motor_velocity_rad_s,
                                    s.load_position_rad, s.load_velocity_rad_s)
        return found
