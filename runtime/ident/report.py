"""After an identification run: estimate, fit, write the model file and the figure,
log the results into the recording, and describe it all for the summary JSON."""

from __future__ import annotations

import re
import threading
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from runtime.config.load import Experiment
from runtime.errors import MotionbenchError
from runtime.ident.analysis import Identification, identify
from runtime.ident.fit import FitResult
from runtime.ident.frf import Frf
from runtime.config.model_file import Model7, ModelFile, Uncertainty, save_model
from runtime.config.schema import PlantParams


# what the analysis may raise on poor data: its own errors, and numerical ones
ANALYSIS_ERRORS = (MotionbenchError, ArithmeticError, ValueError, np.linalg.LinAlgError)


def output_paths(experiment: Experiment, save: Path | None, summary_path: Path | None,
                 model_path: Path | None) -> tuple[Path, Path]:
    """(model file, figure): --model if given, else next to --summary, else next to --save,
    else `<preset name>.model.yaml` in the working directory."""
    if model_path is not None:
        stem = model_path.name.removesuffix(".yaml").removesuffix(".model")
        return model_path, model_path.with_name(stem + ".fig4.png")
    base = summary_path or save or Path(experiment.preset.name)
    stem = base.stem if base.suffix else base.name
    return base.with_name(stem + ".model.yaml"), base.with_name(stem + ".fig4.png")


def model_file(experiment: Experiment, ident: Identification, name: str) -> ModelFile:
    """The fitted model in the format of presets/models/paper-model7.yaml."""
    m7, tm = ident.model_7, ident.two_mass
    frf = ident.frf
    return ModelFile(
        name=name, source=f"identified by preset {experiment.preset.name} on rig {experiment.rig.name}",
        model_7=Model7(**m7.params) if m7 else None,
        two_mass=PlantParams.model_validate(tm.params) if tm else None,
        uncertainty=Uncertainty(model_7=m7.std if m7 else {}, two_mass=tm.std if tm else {}),
        identification={"preset": experiment.preset.name, "rig": experiment.rig.name,
                        "signal": experiment.preset.excitation.signal,
                        "f_min_hz": float(frf.frequencies_hz[0]), "f_max_hz": float(frf.frequencies_hz[-1]),
                        "frequencies": int(len(frf.frequencies_hz)), "periods": int(frf.periods),
                        "realisations": int(frf.realisations),
                        **({"chi2_reduced_model_7": float(m7.chi2_reduced)} if m7 and m7.std else {}),
                        "date": datetime.now(timezone.utc).isoformat(timespec="seconds")},
    )


def _params(fit: FitResult | None) -> dict[str, dict[str, float]] | None:
    if fit is None:
        return None
    return {n: {"value": v, "std": fit.std.get(n)} for n, v in fit.params.items()}  # std None: derived


def uncertainty_sources(frf: Frf) -> dict[str, Any]:
    """How the FRF's uncertainty was estimated and, over random-phase realisations, how much
    of it is nonlinear distortion: per output the median over frequencies (first input) of
    the total std over the noise std (1: noise only; ripple, cogging, friction raise it)."""
    if frf.realisations == 1:
        return {"from": f"the spread of {frf.periods} periods (noise only; what repeats every "
                        "period, such as ripple or cogging, is not seen)"}
    if frf.noise_std is None:
        return {"from": f"the spread of {frf.realisations} random-phase realisations of one period each "
                        "(best linear approximation: noise and nonlinear distortion, not told apart)"}
    ratio = frf.std[:, :, 0] / np.maximum(frf.noise_std[:, :, 0], 1e-300)
    return {"from": f"the spread of {frf.realisations} random-phase realisations (best linear "
                    "approximation: noise and nonlinear distortion)",
            "total_over_noise_std_median": {o: float(np.median(ratio[:, i])) for i, o in enumerate(frf.outputs)}}


def describe(ident: Identification) -> dict[str, Any]:
    """The identification part of the summary JSON."""
    frf = ident.frf
    return {"inputs": list(frf.inputs), "outputs": list(frf.outputs), "periods": frf.periods,
            "realisations": frf.realisations, "uncertainty": uncertainty_sources(frf),
            "frequencies": {"count": int(len(frf.frequencies_hz)), "min_hz": float(frf.frequencies_hz[0]),
                            "max_hz": float(frf.frequencies_hz[-1])},
            "coherence_median": {o: float(np.median(frf.coherence[:, i])) for i, o in enumerate(frf.outputs)},
            "crest_factor": ident.schedule.excitation.crest_factor,
            "model_7": _params(ident.model_7), "two_mass": _params(ident.two_mass),
            "chi2_reduced": {f.structure: f.chi2_reduced for f in (ident.model_7, ident.two_mass) if f}}


def run_identification(experiment: Experiment, signals: dict[str, np.ndarray], save: Path | None,
                       summary_path: Path | None, model_path: Path | None) -> dict[str, Any]:
    """Everything after the run; returns the summary's `identification` section.

    Raises:
        IdentificationError: the data do not suffice (e.g. the run stopped early).
    """
    started = time.perf_counter()
    ident = identify(experiment, signals)
    out = describe(ident)
    model_at, figure_at = output_paths(experiment, save, summary_path, model_path)
    if ident.model_7 is not None:
        name = re.sub(r"[^A-Za-z0-9_.-]", "-", model_at.name.removesuffix(".yaml").removesuffix(".model"))[:64]
        save_model(model_file(experiment, ident, name), model_at,
                   "Fitted by motionbench (runtime/ident); the format of presets/models/paper-model7.yaml.")
        out["model_file"] = str(model_at)
    from runtime.ident.figure import fitted_responses, save_figure  # matplotlib: only in save_figure

    out["figure"] = str(save_figure(ident, figure_at, f"{experiment.preset.name} on {experiment.rig.name}"))
    if save is not None:
        from runtime.telemetry.ident_log import log_identification

        log_identification(save, ident, fitted_responses(ident, 2 * np.pi * ident.frf.frequencies_hz))
        out["recorded"] = True
    out["analysis_s"] = time.perf_counter() - started
    return out


def format_identification(section: dict[str, Any]) -> str:
    """A few lines for the terminal."""
    if "error" in section:
        return f"  identification FAILED: {section['error']}"
    lines = [f"  identification: {section['frequencies']['count']} frequencies "
             f"{section['frequencies']['min_hz']:.3g}..{section['frequencies']['max_hz']:.3g} Hz, "
             f"{section['periods']} periods, analysis {section['analysis_s']:.1f} s"]
    m7 = section.get("model_7")
    if m7:
        lines.append("  model (7): " + ", ".join(f"{n} {p['value']:.4g}" + (f"+-{p['std']:.2g}" if p["std"] is not None else "")
                                                 for n, p in m7.items()))
    for key in ("model_file", "figure"):
        if key in section:
            lines.append(f"  {key.replace('_', ' ')}: {section[key]}")
    return "\n".join(lines)


def identify_when_ended(run: Any) -> threading.Thread:
    """For runs started through the server (`motionbench serve`): a thread that waits for
    the run's end, then identifies and puts the summary section into `run.info`
    (`identification`, or `{"error": ...}`), which the status reply carries."""

    def work() -> None:
        run.ended.wait()
        if run.info.get("tripped"):
            run.info["identification"] = {"error": "the run tripped; nothing identified"}
            return
        run.info["identification_pending"] = True  # the status says the analysis is under way
        try:
            run.info["identification"] = run_identification(run.experiment, run.signals(), run.save_path,
                                                            None, None)
        except ANALYSIS_ERRORS as exc:
            run.info["identification"] = {"error": f"{type(exc).__name__}: {exc}"}
        finally:
            run.info.pop("identification_pending", None)

    thread = threading.Thread(target=work, name="identification", daemon=True)
    thread.start()
    return thread
