"""One exception root for the runtime, one subclass per area.

Every message is meant for the person at the bench: it says what is wrong and,
where it can, what is allowed instead.
"""

from __future__ import annotations


class MotionbenchError(Exception):
    """Root of every error the runtime raises on purpose."""


class ConfigError(MotionbenchError, ValueError):
    """A rig or preset file (or a value for one) is not valid.

    Attributes:
        problems: one line per problem, each naming the file, the field path and
            what is allowed.
    """

    def __init__(self, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class BackendError(MotionbenchError):
    """A plant backend failed to open, exchange data or close."""


class IpcError(MotionbenchError):
    """A command could not be sent, was malformed, or the runtime is unreachable."""


class CommandRefused(MotionbenchError):
    """The runtime understood a command and refused it; the message says why."""


class TelemetryError(MotionbenchError):
    """The recording or the live viewer connection failed."""


class IdentificationError(MotionbenchError):
    """An identification could not be estimated or fitted from the recorded data."""


class RecordingError(TelemetryError):
    """A recording (.rrd) is missing, not a rerun file, truncated, or not of a motionbench run."""
