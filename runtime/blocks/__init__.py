"""Control blocks of the real-time cycle (DESIGN section 4).

Each block is a small object with its sample period fixed at construction, explicit
state, `reset(...)` and an update method returning a float; no clock inside and no
allocation in the update. Blocks take plain numbers and arrays: a preset's specs become
blocks in runtime.design.preset_blocks, designs (gains, impulses, matrices) in runtime.design.
"""

from __future__ import annotations

from runtime.blocks.cascade import CascadeController, VelocityLoop
from runtime.blocks.estimators import EncoderVelocity
from runtime.blocks.filters import LowPass1, LowPass2, Passthrough
from runtime.blocks.pid import Pid
from runtime.blocks.references import Ramp, Reference, SCurve, Sequence, Step, Trapezoid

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
]
