"""A figure like the paper's Fig. 4: the measured FRF with its confidence region, the
fitted models' responses and the coherence. matplotlib is imported here only (never
by the loop process), with the Agg backend: no display is needed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from runtime.ident.analysis import Identification
from runtime.ident.models import model7_response, plant_of, two_mass_response

_NAMES = {"motor.velocity_rad_s": "motor velocity", "load.velocity_rad_s": "load velocity",
          "motor.torque_cmd_nm": "motor torque", "load.torque_cmd_nm": "load torque"}


def _db(x: np.ndarray) -> np.ndarray:
    return 20 * np.log10(np.maximum(np.abs(x), 1e-12))


def _phase_deg(g: np.ndarray, reference: np.ndarray | None) -> np.ndarray:
    """Unwrapped phase [deg]; next to a fitted response, the FRF's phase is taken relative
    to it, so that noisy bins do not add turns."""
    if reference is None:
        return np.degrees(np.unwrap(np.angle(g)))
    return np.degrees(np.unwrap(np.angle(reference)) + np.angle(g / reference))


def fitted_responses(ident: Identification, w_rad_s: np.ndarray) -> dict[str, np.ndarray]:
    """(F, ny, nu) responses of the fitted models on the FRF's inputs and outputs."""
    frf, out = ident.frf, {}
    columns = [0 if name.startswith("motor") else 1 for name in frf.inputs]
    if ident.two_mass is not None:
        out["two-mass fit"] = two_mass_response(plant_of(ident.two_mass.params), ident.period_s, w_rad_s)[:, :, columns]
    if ident.model_7 is not None and 0 in columns:
        g = np.full((len(w_rad_s), len(frf.outputs), len(frf.inputs)), np.nan, dtype=complex)
        g[:, 0, columns.index(0)] = model7_response(ident.model_7.params, ident.period_s, w_rad_s)
        out["model (7) fit"] = g
    return out


def save_figure(ident: Identification, path: Path, title: str) -> Path:
    """Bode magnitude, phase and coherence of every FRF entry; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frf = ident.frf
    fits = fitted_responses(ident, 2 * np.pi * frf.frequencies_hz)
    entries = [(i, j) for j in range(len(frf.inputs)) for i in range(len(frf.outputs))]
    fig, axes = plt.subplots(3, len(entries), figsize=(4.2 * len(entries), 8), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [3, 2, 1]})
    for col, (i, j) in enumerate(entries):
        _plot_entry(axes[:, col], ident, i, j, {label: fit[:, i, j] for label, fit in fits.items()})
    axes[0, 0].legend(loc="lower left", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_entry(axes, ident: Identification, i: int, j: int, fits: dict[str, np.ndarray]) -> None:
    """One column: magnitude with the confidence region and fits, phase, coherence."""
    frf = ident.frf
    f, g, radius = frf.frequencies_hz, frf.response[:, i, j], frf.radius[:, i, j]
    mag, phase, coherence = axes
    fits = {label: fit for label, fit in fits.items() if not np.all(np.isnan(fit))}
    floor_db = float(np.min(_db(g))) - 20.0  # a bound reaching zero would pull the axis to -240 dB
    mag.fill_between(f, np.maximum(_db(np.maximum(np.abs(g) - radius, 1e-12)), floor_db), _db(np.abs(g) + radius),
                     color="C0", alpha=0.25, lw=0, label=f"{frf.level:.0%} bounds")
    mag.semilogx(f, _db(g), "C0.", ms=2, label="FRF")
    phase.semilogx(f, _phase_deg(g, next(iter(fits.values()), None)), "C0.", ms=2)
    for n, (label, fitted) in enumerate(fits.items(), start=1):
        mag.semilogx(f, _db(fitted), f"C{n}-", lw=1, label=label)
        phase.semilogx(f, np.degrees(np.unwrap(np.angle(fitted))), f"C{n}-", lw=1)
    coherence.semilogx(f, frf.coherence[:, i], "C7-", lw=0.8)
    mag.set_title(f"{_NAMES.get(frf.inputs[j], frf.inputs[j])} -> {_NAMES.get(frf.outputs[i], frf.outputs[i])}")
    mag.set_ylabel("magnitude [dB rad/s per N*m]")
    phase.set_ylabel("phase [deg]")
    coherence.set_ylabel("coherence with r")
    coherence.set_ylim(0, 1.05)
    coherence.set_xlabel("frequency [Hz]")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
