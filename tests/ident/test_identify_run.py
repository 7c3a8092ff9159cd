"""Full identification runs headless through the real runtime (loop process, simulator,
recording), then the estimate and fits in this process: the fit must recover the
simulator's true parameters (issue 5's tolerances) and the outputs must be complete."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from rerun.chunk import RrdReader

from runtime.config.schema import Rig
from runtime.headless import run_headless
from runtime.config.model_file import load_model
from runtime.ident.models import model7_from_plant, two_mass_response
from runtime.presets import load_preset
from runtime.telemetry.readback import read_recording

pytestmark = pytest.mark.slow
PRESETS = Path(__file__).resolve().parents[2] / "presets"

# issue 5: resonance and anti-resonance within 2 %, damping ratios within 30 %, gain within 5 %
RELATIVE = {"w_n_rad_s": 0.02, "w_z_rad_s": 0.02, "xi_n": 0.30, "xi_z": 0.30, "K": 0.05}
DELAY_S = 0.2e-3
INSIDE_BOUNDS = 0.90  # share of bins whose true response lies in the 95 % bounds (motor entry)


def noisy_quantized_rig(folder: Path) -> Path:
    """The default rig (sim-paper) with encoder quantization and measurement noise on."""
    data = yaml.safe_load((PRESETS / "rigs" / "sim-paper.yaml").read_text())
    data["name"] = "sim-paper-noisy"
    data["sim"] = {"encoder_quantization": True, "encoder_counts_per_rev": 20000,
                   "noise": {"velocity_rad_s": 0.05, "torque_nm": 0.001}, "seed": 7}
    path = folder / "sim-paper-noisy.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module", params=["noisy", "real"])
def identified(request, tmp_path_factory: pytest.TempPathFactory) -> tuple[int, dict, Path, Rig]:
    """identify-multisine on the noisy+quantized default rig, and on its own rig
    (sim-paper-real: also friction, ripple, cogging, imbalance, saturation)."""
    out = tmp_path_factory.mktemp(f"ident-{request.param}")
    rig = str(noisy_quantized_rig(out)) if request.param == "noisy" else None
    code, summary = run_headless("identify-multisine", rig=rig, save=out / "id.rrd", summary_path=out / "id.json",
                                 as_fast_as_possible=True)
    return code, summary, out, load_preset("identify-multisine", rig).rig


def test_the_run_succeeds_and_writes_model_figure_summary(identified) -> None:
    code, summary, out, _ = identified
    assert code == 0 and not summary["tripped"]
    on_disk = json.loads((out / "id.json").read_text())["identification"]
    assert on_disk["model_file"] == str(out / "id.model.yaml")
    assert on_disk["figure"] == str(out / "id.fig4.png")
    assert (out / "id.fig4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    model = load_model(out / "id.model.yaml")
    assert model.model_7.w_n_rad_s == pytest.approx(on_disk["model_7"]["w_n_rad_s"]["value"])
    assert model.uncertainty.model_7["K"] == pytest.approx(on_disk["model_7"]["K"]["std"])
    assert set(on_disk["two_mass"]) == set(model.two_mass.model_dump()) - {"flywheels_kg_m2", "flywheel"}


def test_fit_recovers_the_simulators_parameters(identified) -> None:
    _, summary, _, rig = identified
    true = model7_from_plant(rig.plant)
    fitted = {name: p["value"] for name, p in summary["identification"]["model_7"].items()}
    print(f"{rig.name}: " + ", ".join(f"{n} {fitted[n]:.5g} (true {true[n]:.5g}, {fitted[n] / true[n] - 1:+.2%})"
                                      for n in fitted))
    for name, tolerance in RELATIVE.items():
        assert fitted[name] == pytest.approx(true[name], rel=tolerance), name
    assert abs(fitted["delay_s"] - true["delay_s"]) < DELAY_S
    two_mass = {name: p["value"] for name, p in summary["identification"]["two_mass"].items()}
    for name in ("motor_inertia_kg_m2", "load_inertia_kg_m2", "shaft_stiffness_nm_per_rad"):
        assert two_mass[name] == pytest.approx(getattr(rig.plant, name), rel=0.03), name


def test_stated_uncertainty_holds_the_truth_on_the_real_rig(identified) -> None:
    """Issue 14: on sim-paper-real ripple, cogging, imbalance and friction repeat every
    period, so the period-to-period spread stated 5-30 times too small a std (truth 6-10
    sigma away). Over random-phase realisations (the preset's) they vary, and the truth of
    K, tau1, w_z and the load inertia lies within 3 stated sigma."""
    _, summary, _, rig = identified
    if rig.name != "sim-paper-real":
        pytest.skip("the real rig's non-idealities are what the realisations are for")
    section = summary["identification"]
    assert section["realisations"] == 6 and "realisations" in section["uncertainty"]["from"]
    true = model7_from_plant(rig.plant)
    checks = [(section["model_7"][n], true[n], n) for n in ("K", "tau1_s", "w_z_rad_s")]
    checks.append((section["two_mass"]["load_inertia_kg_m2"], rig.plant.load_inertia_kg_m2, "load_inertia_kg_m2"))
    for fitted, truth, name in checks:
        sigmas = (fitted["value"] - truth) / fitted["std"]
        print(f"{name}: {fitted['value']:.5g} +- {fitted['std']:.2g}, truth {truth:.5g}: {sigmas:+.2f} sigma")
        assert abs(sigmas) <= 3.0, name


def test_true_response_lies_inside_the_frf_bounds(identified) -> None:
    """Recomputed from the recording, as an offline analysis would."""
    from runtime.ident.analysis import estimate_frf

    _, _, out, rig = identified
    rec = read_recording(out / "id.rrd")
    signals = dict(rec.signals)
    signals["cycle"] = rec.signal_cycles["motor.velocity_rad_s"].astype(float)
    frf, _ = estimate_frf(load_preset("identify-multisine", str(out / "sim-paper-noisy.yaml")
                                      if rig.name == "sim-paper-noisy" else None), signals)
    true = two_mass_response(rig.plant, rig.period_s, 2 * np.pi * frf.frequencies_hz, rig.sim.bending_modes)[:, :, :1]
    inside = np.abs(frf.response - true) <= frf.radius
    print(f"{rig.name}: true response inside the 95 % bounds at {inside[:, 0, 0].mean():.1%} (motor) "
          f"and {inside[:, 1, 0].mean():.1%} (load) of {len(frf.frequencies_hz)} frequencies")
    assert inside[:, 0, 0].mean() >= INSIDE_BOUNDS
    assert inside[:, 1, 0].mean() >= INSIDE_BOUNDS


def view_names(reader: RrdReader) -> set[str]:
    """Display names of the views of every blueprint stored in the file."""
    names = set()
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            if "ViewBlueprint:display_name" in batch.schema.names:
                column = batch.column(batch.schema.names.index("ViewBlueprint:display_name"))
                names |= {v[0] for v in column.to_pylist() if v}
    return names


def test_the_recording_holds_the_identification(identified) -> None:
    _, _, out, _ = identified
    reader = RrdReader(out / "id.rrd")
    paths = {chunk.entity_path for chunk in reader.stream(store=reader.recordings()[0])}
    for entity in ("/identification/frf/motor_velocity/motor_torque/magnitude_db",
                   "/identification/frf/motor_velocity/motor_torque/upper_db",
                   "/identification/coherence/motor",
                   "/identification/fit/model_7/motor_velocity/motor_torque/magnitude_db",
                   "/identification/model"):
        assert entity in paths
    assert {"Velocity", "coherence", "fitted model", "|G| motor torque -> motor velocity [dB]"} <= view_names(reader)
    rec = read_recording(out / "id.rrd")  # the run's channels are still all there, one recording
    assert len(reader.recordings()) == 1 and rec.has_footer
    assert np.max(np.abs(rec.signals["excitation.motor_nm"])) == pytest.approx(0.1)


def test_the_load_motor_as_the_excited_input_open_loop(tmp_path: Path) -> None:
    """Only the load motor excited, no loop closed: the physical model is fitted to
    load torque -> both velocities and model (7) of the motor side derived from it."""
    rig = noisy_quantized_rig(tmp_path)
    code, summary = run_headless("identify-multisine", rig=str(rig), summary_path=tmp_path / "load.json",
                                 overrides=("excitation.input=load", "excitation.loop=open", "excitation.periods=4",
                                            "excitation.realisations=1", "duration_s=22.0"), as_fast_as_possible=True)
    assert code == 0, summary.get("identification")
    section = summary["identification"]
    assert section["inputs"] == ["load.torque_cmd_nm"]
    plant = load_preset("identify-multisine", str(rig)).rig.plant
    for name in ("motor_inertia_kg_m2", "load_inertia_kg_m2", "shaft_stiffness_nm_per_rad"):
        assert section["two_mass"][name]["value"] == pytest.approx(getattr(plant, name), rel=0.03), name
    true = model7_from_plant(plant)
    assert section["model_7"]["w_n_rad_s"]["value"] == pytest.approx(true["w_n_rad_s"], rel=0.02)
    assert section["model_7"]["w_z_rad_s"]["std"] is None  # derived from the physical fit, not fitted
    assert load_model(tmp_path / "load.model.yaml").uncertainty.model_7 == {}
