"""The specimen section: the wing in the tunnel is its own, the model only believes its wing."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml

from sim_core.config.specimen import SpecimenConfig
from sim_core.errors import ConfigError
from sim_core.hybrid.builder import LoopBuilder
from sim_core.hybrid.specimen import specimen_config
from sim_core.model.assembly import build_parts
from sim_core.run_config import load_run_config, run_config_text, with_changes
from sim_core.studies.simulation import simulate_freeflight, simulate_hybrid


def _softer(factor: float):
    config = with_changes(
        dataclasses.replace(load_run_config(), specimen=SpecimenConfig()),
        specimen={"bending_stiffness_factor": factor, "torsion_stiffness_factor": factor},
    )
    return config


def test_a_specimen_section_left_out_is_the_model() -> None:
    config = dataclasses.replace(load_run_config(), specimen=SpecimenConfig())
    assert config.specimen.is_model
    build = LoopBuilder(config)
    assert build.specimen_parts is build.parts


def test_the_embedded_default_specimen_is_not_its_model() -> None:
    """The main job is not a test in which the model knows the specimen: its wing is as built,
    its first modes a few per cent off the beam's: torsion 3 % softer and the mass 1 % higher
    move the torsion mode by sqrt(0.97 / 1.01) - 1 = -2.0 %, the bending modes by sqrt(1.03 /
    1.01) - 1 = +1.0 %."""
    config = load_run_config()
    assert not config.specimen.is_model
    model = build_parts(config).modes.frequencies_hz
    specimen = build_parts(specimen_config(config)).modes.frequencies_hz
    change = specimen / model - 1
    bending, torsion = np.sqrt(1.03 / 1.01) - 1, np.sqrt(0.97 / 1.01) - 1
    assert np.all(
        np.isclose(change, bending, atol=1e-3) | np.isclose(change, torsion, atol=1e-3)
    ), change
    assert np.isclose(change, torsion, atol=1e-3).any(), change


def test_stiffness_factors_scale_every_frequency_by_their_square_root() -> None:
    """EI and GJ both times f with the mass unchanged: every clamped mode's frequency times
    sqrt(f) (K -> f K, M unchanged), an independent fact of the eigenproblem."""
    factor = 0.85
    config = _softer(factor)
    model = build_parts(config).modes.frequencies_hz
    specimen = build_parts(specimen_config(config)).modes.frequencies_hz
    np.testing.assert_allclose(specimen, model * np.sqrt(factor), rtol=1e-4)  # eigen solver


def test_a_mass_factor_scales_every_frequency_by_its_inverse_square_root() -> None:
    factor = 1.10
    model_config = dataclasses.replace(load_run_config(), specimen=SpecimenConfig())
    config = with_changes(model_config, specimen={"mass_factor": factor})
    model = build_parts(config).modes.frequencies_hz
    specimen = build_parts(specimen_config(config)).modes.frequencies_hz
    np.testing.assert_allclose(specimen, model / np.sqrt(factor), rtol=1e-4)


def test_the_loop_runs_the_specimen_and_is_judged_by_its_free_flight() -> None:
    """The load source simulates the specimen, the model keeps its own wing, and the figures
    are against the specimen's own free flight (not the model's)."""
    config = with_changes(_softer(0.85), loop={"duration_s": 1.0})
    result = simulate_hybrid(config)
    specimen = specimen_config(config)
    reference = simulate_freeflight(specimen, build_parts(specimen))
    model_reference = simulate_freeflight(config, build_parts(config))
    peak = result.summary["freeflight_peak_root_bending_moment_nm"]
    assert peak == pytest.approx(reference.summary["peak_root_bending_moment_nm"], rel=1e-12)
    assert abs(peak - model_reference.summary["peak_root_bending_moment_nm"]) > 1e-3 * peak


def test_a_specimen_wing_file_is_read_relative_to_the_run_config(tmp_path, repo) -> None:
    wing = yaml.safe_load((repo / "sim_core" / "data" / "thesis_wing.yaml").read_text())
    (tmp_path / "specimen_wing.yaml").write_text(yaml.safe_dump(wing))
    data = yaml.safe_load((repo / "sim_core" / "data" / "default_run.yaml").read_text())
    data["wing"] = str(repo / "sim_core" / "data" / "thesis_wing.yaml")
    data["specimen"] = {"wing": "specimen_wing.yaml", "mass_factor": 1.1}
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump(data))
    config = load_run_config(path)
    assert config.specimen.wing is not None and not config.specimen.is_model
    # the resolved config (what a bag stores) reads back the same
    again = tmp_path / "again.yaml"
    again.write_text(run_config_text(config))
    assert load_run_config(again).specimen == config.specimen
    data["specimen"] = {"wing": "missing.yaml"}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"specimen\.wing"):
        load_run_config(path)
