"""Identification after the run, in the server (or headless) process: FRF, then fits.

Never imported by the loop process: it takes the recorded channels of a finished run,
rebuilds the excitation schedule from the preset, estimates the FRF with the joint
input-output method and fits model (7) and the physical two-mass model to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.config.load import Experiment
from runtime.errors import IdentificationError
from runtime.ident.design import Schedule, analysis_bins, build_schedule
from runtime.ident.fit import FitResult, fit_model7, fit_two_mass, two_mass_from_model7
from runtime.ident.frf import Frf, estimate
from runtime.ident.models import model7_from_plant, plant_of

OUTPUTS = ("motor.velocity_rad_s", "load.velocity_rad_s")
_INPUTS = {"motor": ("motor.torque_cmd_nm",), "load": ("load.torque_cmd_nm",),
           "both": ("motor.torque_cmd_nm", "load.torque_cmd_nm")}
_REFERENCES = {"motor": ("excitation.motor_nm",), "load": ("excitation.load_nm",),
               "both": ("excitation.motor_nm", "excitation.load_nm")}
_COLUMNS = {"motor": (0,), "load": (1,), "both": (0, 1)}


@dataclass(frozen=True)
class Identification:
    """What an identification run yields."""

    frf: Frf
    model_7: FitResult | None  # needs the motor torque as an input
    two_mass: FitResult | None
    schedule: Schedule
    period_s: float


def identify(experiment: Experiment, signals: dict[str, np.ndarray]) -> Identification:
    """FRF and both fits from a finished identification run's recorded channels.

    Raises:
        IdentificationError: not an identification preset, or the data do not suffice.
    """
    frf, schedule = estimate_frf(experiment, signals)
    return fit_frf(frf, _COLUMNS[experiment.preset.excitation.input], schedule, experiment.rig.period_s)


def estimate_frf(experiment: Experiment, signals: dict[str, np.ndarray]) -> tuple[Frf, Schedule]:
    """The non-parametric FRF of a finished identification run, and its schedule."""
    settings = experiment.preset.excitation
    if settings is None:
        raise IdentificationError(f"{experiment.preset.name} is not an identification preset")
    schedule = build_schedule(settings, experiment.rig.period_s)
    frf = estimate(signals, schedule, analysis_bins(schedule, settings), OUTPUTS,
                   _INPUTS[settings.input], _REFERENCES[settings.input])
    return frf, schedule


def fit_frf(frf: Frf, columns: tuple[int, ...], schedule: Schedule, period_s: float) -> Identification:
    """Model (7) on the collocated entry, then the two-mass model on every entry."""
    w = 2 * np.pi * frf.frequencies_hz
    if 0 not in columns:  # only the load motor excited: model (7) follows from the physical fit
        return _fit_from_load_side(frf, schedule, period_s, w)
    j = columns.index(0)
    model_7 = fit_model7(w, frf.response[:, 0, j], frf.std[:, 0, j], period_s, frf.means)
    two_mass = fit_two_mass(w, frf.response, frf.std, columns, period_s, two_mass_from_model7(model_7.params))
    return Identification(frf, model_7, two_mass, schedule, period_s)


_SWAP = {"motor_inertia_kg_m2": "load_inertia_kg_m2", "load_inertia_kg_m2": "motor_inertia_kg_m2",
         "motor_viscous_friction_nm_s_per_rad": "load_viscous_friction_nm_s_per_rad",
         "load_viscous_friction_nm_s_per_rad": "motor_viscous_friction_nm_s_per_rad"}


def _fit_from_load_side(frf: Frf, schedule: Schedule, period_s: float, w: np.ndarray) -> Identification:
    """Load torque -> load velocity has the structure of model (7) with the roles of the
    two masses swapped (anti-resonance sqrt(k/Im)): fit that for a start, swap the masses
    back, fit the two-mass model, and derive the motor-side model (7) from it (no
    uncertainty: it was not fitted)."""
    load_side = fit_model7(w, frf.response[:, 1, 0], frf.std[:, 1, 0], period_s)
    start = {_SWAP.get(n, n): v for n, v in two_mass_from_model7(load_side.params).items()}
    two_mass = fit_two_mass(w, frf.response, frf.std, (1,), period_s, start)
    derived = model7_from_plant(plant_of(two_mass.params))
    model_7 = FitResult("model_7", derived, {}, two_mass.chi2_reduced, two_mass.bins)
    return Identification(frf, model_7, two_mass, schedule, period_s)
