"""Fits and model files: model (7) of the sim's physics, fits on FRFs with known noise,
the paper's model file and the round trip of a fitted one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from runtime.config.schema import PlantParams
from runtime.errors import ConfigError
from runtime.ident.fit import fit_model7, fit_two_mass, two_mass_from_model7
from runtime.config.model_file import Model7, ModelFile, Uncertainty, load_model, save_model
from runtime.ident.models import MODEL7_NAMES, model7_from_plant, model7_response, two_mass_response

PRESETS = Path(__file__).resolve().parents[2] / "presets"
PAPER = yaml.safe_load((PRESETS / "models" / "paper-model7.yaml").read_text())
T = 1e-3
W = 2 * np.pi * np.arange(1, 820) / 4.096  # the bins of identify-multisine


def test_model7_of_the_physical_parameters_is_the_papers() -> None:
    derived = model7_from_plant(PlantParams.model_validate(PAPER["two_mass"]))
    for name in MODEL7_NAMES:
        assert derived[name] == pytest.approx(PAPER["model_7"][name], rel=2e-3), name


def test_model7_and_two_mass_responses_agree() -> None:
    plant = PlantParams.model_validate(PAPER["two_mass"])
    np.testing.assert_allclose(model7_response(model7_from_plant(plant), T, W), two_mass_response(plant, T, W)[:, 0, 0],
                               rtol=1e-6)


def noisy(g: np.ndarray, rel: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    std = rel * np.abs(g)
    return g + std / np.sqrt(2) * (rng.standard_normal(g.shape) + 1j * rng.standard_normal(g.shape)), std


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_model7_fit_recovers_parameters_within_their_uncertainty(seed: int) -> None:
    true = dict(PAPER["model_7"])
    g, std = noisy(model7_response(true, T, W), 0.02, seed)
    fit = fit_model7(W, g, std, T)
    assert fit.chi2_reduced == pytest.approx(1.0, abs=0.15)
    for name in MODEL7_NAMES:
        assert abs(fit.params[name] - true[name]) < 4 * fit.std[name], name


def test_two_mass_fit_from_the_model7_start() -> None:
    plant = PlantParams.model_validate(PAPER["two_mass"])
    g, std = noisy(two_mass_response(plant, T, W)[:, :, :1], 0.02, 5)
    start = two_mass_from_model7(fit_model7(W, g[:, 0, 0], std[:, 0, 0], T).params)
    fit = fit_two_mass(W, g, std, (0,), T, start)
    for name in ("motor_inertia_kg_m2", "load_inertia_kg_m2", "shaft_stiffness_nm_per_rad", "network_delay_s"):
        assert fit.params[name] == pytest.approx(getattr(plant, name), rel=0.01), name


def test_the_papers_model_file_loads_by_name() -> None:
    model = load_model("paper-model7")
    assert model.model_7.w_n_rad_s == 263.0 and model.two_mass.shaft_stiffness_nm_per_rad == 15.318


def test_fitted_model_file_round_trips(tmp_path: Path) -> None:
    model = ModelFile(name="fit-1", source="test", model_7=Model7(**PAPER["model_7"]),
                      two_mass=PlantParams.model_validate(PAPER["two_mass"]),
                      uncertainty=Uncertainty(model_7={"K": 3.0}), identification={"periods": 6, "signal": "prbs"})
    path = tmp_path / "fit-1.model.yaml"
    save_model(model, path, "a comment")
    assert path.read_text().startswith("# a comment\n")
    assert load_model(path) == model
    assert set(yaml.safe_load(path.read_text())["two_mass"]) == set(PAPER["two_mass"])  # the paper's format


def test_a_bad_model_file_names_file_and_field(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("name: bad\nsource: x\nmodel_7: {K: -1.0, tau1_s: 0.5, tau2_s: 0.0, xi_z: 0.01, "
                    "w_z_rad_s: 100.0, xi_n: 0.02, w_n_rad_s: 200.0, delay_s: 0.0}\n")
    with pytest.raises(ConfigError) as info:
        load_model(path)
    assert f"{path}: model_7.K: Input should be greater than 0" in info.value.problems[0]


def test_output_paths_follow_model_then_summary_then_save(tmp_path: Path) -> None:
    from runtime.ident.report import output_paths
    from runtime.presets import load_preset

    exp = load_preset("identify-multisine")
    assert output_paths(exp, tmp_path / "a.rrd", tmp_path / "b.json", tmp_path / "m.yaml") == (
        tmp_path / "m.yaml", tmp_path / "m.fig4.png")
    assert output_paths(exp, tmp_path / "a.rrd", tmp_path / "run.v2.json", None) == (
        tmp_path / "run.v2.model.yaml", tmp_path / "run.v2.fig4.png")
    assert output_paths(exp, tmp_path / "a.rrd", None, None) == (tmp_path / "a.model.yaml", tmp_path / "a.fig4.png")
    assert output_paths(exp, None, None, None) == (Path("identify-multisine.model.yaml"),
                                                   Path("identify-multisine.fig4.png"))


def test_a_fitted_model_in_the_models_folder_is_named_like_the_papers(tmp_path: Path, monkeypatch) -> None:
    """What a tuning preset does: name a model file; a fitted one saved with
    `--model presets/models/NAME.yaml` is found by NAME."""
    (tmp_path / "models").mkdir()
    monkeypatch.setenv("MOTIONBENCH_PRESETS", str(tmp_path))
    model = ModelFile(name="bench-3", source="fit", model_7=Model7(**PAPER["model_7"]))
    save_model(model, tmp_path / "models" / "bench-3.yaml")
    assert load_model("bench-3") == model
    with pytest.raises(ConfigError, match="no such model file .*models in .*: bench-3"):
        load_model("bench-4")
