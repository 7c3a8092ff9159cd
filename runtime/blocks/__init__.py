"""Control blocks of the real-time cycle (DESIGN section 4).

Each block is a small object with its sample period fixed at construction, explicit
state, `reset(...)` and an update method returning a float; no clock inside and no
allocation in the update. Builders (`make_*`, `build_*`) turn preset specs into blocks.
"""

from __future__ import annotations

from runtime.blocks.cascade import (
    CascadeController,
    VelocityLoop,
    build_cascade,
    build_velocity_loop,
)
from runtime.blocks.estimators import EncoderVelocity, make_velocity_estimator
from runtime.blocks.filters import LowPass1, LowPass2, Passthrough, make_filter
from runtime.blocks.pid import Pid
from runtime.blocks.references import (
    Ramp,
    Reference,
    SCurve,
    Sequence,
    Step,
    Trapezoid,
    make_reference,
)

__all__ = [
    "CascadeController",
    "EncoderVelocity",
    "LowPass1",
    "LowPass2",
    "Passthrough",
    "Pid",
    "Ramp",
    "Reference",
    "SCurve",
    "Sequence",
    "Step",
    "Trapezoid",
    "VelocityLoop",
    "build_cascade",
    "build_velocity_loop",
    "make_filter",
    "make_reference",
    "make_velocity_estimator",
]
