"""Plant backends: the simulator and EtherCAT drives (pysoem), behind one Protocol."""

from __future__ import annotations

from runtime.backends.base import BackendStatus, PlantBackend, Sensors
from runtime.config.schema import Rig
from runtime.errors import BackendError

__all__ = ["BackendStatus", "PlantBackend", "Sensors", "make_backend"]


def make_backend(rig: Rig, seed: int | None = None) -> PlantBackend:
    """The backend a rig names, not yet opened."""
    if rig.backend == "sim":
        from runtime.backends.sim import SimBackend

        return SimBackend(rig, seed=seed)
    if rig.backend == "ethercat":
        from runtime.backends.ethercat import EtherCatBackend

        return EtherCatBackend(rig)
    raise BackendError(f"rig {rig.name}: backend {rig.backend!r} is not available")
