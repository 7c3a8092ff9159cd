"""The feedforward of eq. (9) on a design plant: its inverse's numbers and its lead."""

from __future__ import annotations

from runtime.blocks.feedforward import ModelInverseFeedforward
from runtime.config.schema import PlantParams


def default_lead_s(plant: PlantParams, dt_s: float) -> float:
    """Network delay + current-loop lag + half a period [s]."""
    return plant.network_delay_s + plant.current_loop_lag_s + 0.5 * dt_s


def model_inverse_feedforward(plant: PlantParams, lead_s: float) -> ModelInverseFeedforward:
    """Eq. (9)'s inverse of the load-side model of `plant`, its torque evaluated lead_s ahead."""
    return ModelInverseFeedforward(plant.motor_inertia_kg_m2, plant.total_load_inertia_kg_m2,
                                   plant.shaft_stiffness_nm_per_rad, plant.motor_viscous_friction_nm_s_per_rad,
                                   plant.load_viscous_friction_nm_s_per_rad, lead_s)
