"""The signals recorded every cycle: their names (dotted, with units) and row indices.

The loop writes one row of these per cycle into the shared-memory ring; the
forwarder turns a name `a.b` into the rerun entity `a/b`. `cycle` and `time_s` are
the two index channels (rerun timelines `cycle` and `time`).
"""

from __future__ import annotations

CHANNELS: tuple[str, ...] = (
    "cycle",
    "time_s",
    "motor.position_rad",
    "motor.velocity_rad_s",
    "motor.torque_cmd_nm",  # what the supervisor wrote
    "motor.torque_nm",  # torque actual reported by the drive
    "load.position_rad",
    "load.velocity_rad_s",
    "load.torque_cmd_nm",
    "load.torque_nm",
    "shaft.twist_rad",  # motor angle - load angle
    "reference.position_rad",
    "reference.velocity_rad_s",
    "error.position_rad",  # reference - measurement (motor side)
    "error.velocity_rad_s",
    "controller.velocity_ref_rad_s",  # the inner velocity loop's reference
    "controller.velocity_est_rad_s",  # the velocity the loop feeds back
    "controller.p_nm",
    "controller.i_nm",
    "controller.d_nm",
    "controller.torque_nm",  # controller output before the supervisor
    "disturbance.torque_nm",  # the second motor's requested torque
    "safety.state",  # runtime.safety.supervisor: 0 idle, 1 running, 2 stopping, 3 tripped
    "timing.lateness_us",  # wake-up after the deadline
    "timing.compute_us",  # read to write
    "timing.overruns",  # cycles whose period exceeded 1.5 T, counted since the start
    "bus.ok",  # 1 when the backend's data exchange was complete
    "excitation.motor_nm",  # identification torque added to the motor (runtime/ident)
    "excitation.load_nm",  # identification torque added to the load motor
)

INDEX: dict[str, int] = {name: i for i, name in enumerate(CHANNELS)}

# row indices used in the cycle (module constants: a dict lookup per cycle would cost)
CYCLE = INDEX["cycle"]
TIME = INDEX["time_s"]
MOTOR_POS = INDEX["motor.position_rad"]
MOTOR_VEL = INDEX["motor.velocity_rad_s"]
MOTOR_CMD = INDEX["motor.torque_cmd_nm"]
MOTOR_TQ = INDEX["motor.torque_nm"]
LOAD_POS = INDEX["load.position_rad"]
LOAD_VEL = INDEX["load.velocity_rad_s"]
LOAD_CMD = INDEX["load.torque_cmd_nm"]
LOAD_TQ = INDEX["load.torque_nm"]
TWIST = INDEX["shaft.twist_rad"]
REF_POS = INDEX["reference.position_rad"]
REF_VEL = INDEX["reference.velocity_rad_s"]
ERR_POS = INDEX["error.position_rad"]
ERR_VEL = INDEX["error.velocity_rad_s"]
CTRL_VREF = INDEX["controller.velocity_ref_rad_s"]
CTRL_VEST = INDEX["controller.velocity_est_rad_s"]
CTRL_P = INDEX["controller.p_nm"]
CTRL_I = INDEX["controller.i_nm"]
CTRL_D = INDEX["controller.d_nm"]
CTRL_OUT = INDEX["controller.torque_nm"]
DIST = INDEX["disturbance.torque_nm"]
SAFETY_STATE = INDEX["safety.state"]
LATENESS = INDEX["timing.lateness_us"]
COMPUTE = INDEX["timing.compute_us"]
OVERRUNS = INDEX["timing.overruns"]
BUS_OK = INDEX["bus.ok"]
EXC_MOTOR = INDEX["excitation.motor_nm"]
EXC_LOAD = INDEX["excitation.load_nm"]

# channels whose samples are wall-clock measurements: they differ between two runs
# of the same preset and seed, everything else is bit-identical (as-fast-as-possible)
WALL_CLOCK_CHANNELS = frozenset({"timing.lateness_us", "timing.compute_us", "timing.overruns"})
