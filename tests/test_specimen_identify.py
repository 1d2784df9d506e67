"""Specimen identification (sim_core.studies.specimen_*; ``hybrid-tunnel specimen identify``).

References: the simulated tunnel's specimen section (the truth the load source runs), the full
eigenproblem of the beam (:func:`sim_core.model.assembly.build_parts`) for the reduced basis, the
wing's mass from its mass matrix plus the strips' apparent mass ``pi rho b^2`` in closed form for
still air, and the free flight of the specimen for the corrected run (issue 18's acceptance:
within 5 % root moment on servo_hydraulic with the compensator told the rig).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from ros_nodes.cli.main import main
from sim_core.errors import RecordError
from sim_core.hybrid.specimen import scaled_wing, specimen_config, still_air
from sim_core.loop.platform_config import PlatformConfig
from sim_core.model.assembly import build_parts
from sim_core.run_config import (
    DEFAULT_RUN_CONFIG,
    RunConfig,
    load_run_config,
    with_changes,
)
from sim_core.structure.beam_config import load_beam_config
from sim_core.structure.modal import mass_properties
from sim_core.studies.multisine import ExcitationConfig, design_excitation
from sim_core.studies.simulation import simulate_hybrid
from sim_core.studies.specimen_identify import (
    check_fit,
    corrected_config,
    identify_specimen,
)
from sim_core.studies.specimen_model import ParametricWing, WingParameters, wing_response
from sim_core.studies.specimen_record import record_pretest

EXCITATION = ExcitationConfig(
    f_min_hz=0.5, f_max_hz=50.0, n_lines=40, n_periods=4, n_settle_periods=5
)
"""A coarse but sufficient pre-test: 22 s per wind condition, lines 0.5-50 Hz over the first
bending and torsion modes, the ringing of the first mode (tau 1.9 s wind off) settled."""

CASES = {
    "15 % stiffer": {"bending_stiffness_factor": 1.15, "torsion_stiffness_factor": 1.15},
    "15 % softer": {"bending_stiffness_factor": 0.85, "torsion_stiffness_factor": 0.85},
    "10 % heavier": {"mass_factor": 1.10},
    "lift slope 2 pi": {"lift_slope": "two_pi"},
}


def _rig() -> RunConfig:
    """servo_hydraulic (12 ms, 12 Hz); the compensator is told that rig (the default)."""
    return dataclasses.replace(load_run_config(), platform=PlatformConfig.preset("servo_hydraulic"))


def _moment_error(config: RunConfig) -> tuple[float, dict]:
    summary = simulate_hybrid(config).summary
    return summary["vs_freeflight_moment_x_nm"]["normalized_peak_error"], summary


@pytest.fixture(scope="module")
def wing() -> ParametricWing:
    return ParametricWing(_rig())


@pytest.fixture(scope="module")
def identified(wing: ParametricWing) -> dict:
    """Each case identified from its own wind-off and wind-on records."""
    out = {}
    for name, specimen in CASES.items():
        config = with_changes(_rig(), specimen=specimen)
        excitation = design_excitation(EXCITATION, config.platform.limits(), config.loop.period_s)
        off = record_pretest(config, excitation, wind_on=False)
        on = record_pretest(config, excitation, wind_on=True)
        fit = identify_specimen(config, off, on, excitation, wing=wing)
        out[name] = (config, fit)
    return out


def test_the_reduced_basis_wing_is_the_full_eigenproblem(wing: ParametricWing) -> None:
    """Frequencies and the root-load response of the reduced-basis wing against the beam built
    and solved in full at the same factors (build_parts of the scaled wing)."""
    config = wing.config
    f = np.array([0.5, 4.0, 12.0, 24.0, 36.0, 50.0])
    for p in (WingParameters(1.2, 0.8, 1.1, 0.03), WingParameters(0.8, 1.3, 0.9)):
        scaled = scaled_wing(config.wing, bending=p.bending, torsion=p.torsion, mass=p.mass)
        full_config = dataclasses.replace(config, wing=scaled)
        if p.damping_ratio is not None:
            full_config = with_changes(full_config, structure={"damping_ratio": p.damping_ratio})
        full = build_parts(full_config)
        reduced = wing.parts(p)
        np.testing.assert_allclose(
            reduced.modes.frequencies_hz, full.modes.frequencies_hz, rtol=1e-4
        )
        g_full, g_reduced = wing_response(full, f), wing_response(reduced, f)
        scale = np.abs(g_full).max(axis=1, keepdims=True)
        assert np.max(np.abs(g_reduced - g_full) / scale) < 1e-3


def test_still_air_keeps_the_apparent_mass_and_nothing_else(wing: ParametricWing) -> None:
    """Wind off, slow heave: the lift on the balance is the inertia of the wing and of the air it
    carries, F_z = (m + pi rho b^2 s) omega^2 z; the circulatory lift (wind on) is gone."""
    config = wing.config
    parts = build_parts(config)
    mass = mass_properties(parts.beam).mass_kg
    b = 0.5 * config.wing.chord_m
    apparent = math.pi * config.aero.density_kg_m3 * b**2 * config.wing.span_m
    f = np.array([0.2])
    omega2 = (2 * math.pi * f[0]) ** 2
    off = wing_response(still_air(parts), f)[0, 0, 0]
    assert off.real / omega2 == pytest.approx(mass + apparent, rel=2e-3)
    assert abs(off.imag) < 1e-3 * abs(off)
    on = wing_response(parts, f)[0, 0, 0]
    assert abs(on - off) > 10 * abs(off)  # at 20 m/s the circulatory lift dominates


@pytest.mark.parametrize("case", list(CASES))
def test_identified_factors_are_the_specimens(case: str, identified: dict) -> None:
    config, fit = identified[case]
    specimen = config.specimen
    p = fit.parameters
    assert p.bending == pytest.approx(specimen.bending_stiffness_factor, rel=0.01)
    assert p.torsion == pytest.approx(specimen.torsion_stiffness_factor, rel=0.015)
    assert p.mass == pytest.approx(specimen.mass_factor, rel=0.01)
    assert p.damping_ratio == pytest.approx(config.structure.damping_ratio, rel=0.05)
    true_slope = specimen_config(config).aero.lift_slope_per_rad()
    assert corrected_config(config, fit).aero.lift_slope_per_rad() == pytest.approx(
        true_slope, rel=0.01
    )
    assert fit.lift_slope == (specimen.lift_slope or config.aero.lift_slope)
    check_fit(fit)  # trusted


@pytest.mark.parametrize("case", list(CASES))
def test_the_corrected_model_follows_the_specimen_within_5_percent(
    case: str, identified: dict
) -> None:
    """Issue 18's acceptance: stable and within 5 % root moment against the specimen's own
    free flight, the tunnel's wing unchanged by the correction."""
    config, fit = identified[case]
    corrected = corrected_config(config, fit)
    tunnel, tunnel_after = specimen_config(config), specimen_config(corrected)
    assert tunnel_after.wing.segments == tunnel.wing.segments
    assert tunnel_after.aero.lift_slope_per_rad() == tunnel.aero.lift_slope_per_rad()
    assert tunnel_after.structure.damping_ratio == tunnel.structure.damping_ratio
    error, summary = _moment_error(corrected)
    assert summary["fault"] is None and not summary["guard_fault"], summary["fault"]
    assert summary["final_state"] != "fault"
    assert error < 0.05, f"{case}: {100 * error:.2f} % after the correction"


def test_without_the_correction_the_stiffer_wing_is_not_within_5_percent() -> None:
    """The same run with the model's own wing: the stiffer specimen goes unstable on
    servo_hydraulic (issue 18), so the acceptance above measures the correction."""
    config = with_changes(_rig(), specimen=CASES["15 % stiffer"])
    error, summary = _moment_error(config)
    assert error > 0.05 or summary["fault"] is not None


def _records(config: RunConfig, excitation_config: ExcitationConfig = EXCITATION):
    excitation = design_excitation(
        excitation_config, config.platform.limits(), config.loop.period_s
    )
    off = record_pretest(config, excitation, wind_on=False)
    return excitation, off


def test_refusals_name_why(wing: ParametricWing) -> None:
    config = _rig()
    excitation, off = _records(config)
    bad = off.wrench.copy()
    bad[excitation.segments[0].analysed_start + 7, 2] = np.nan
    with pytest.raises(RecordError, match="non-finite balance wrench at tick"):
        identify_specimen(config, dataclasses.replace(off, wrench=bad), None, excitation, wing=wing)
    windy = dataclasses.replace(off, speed_m_s=20.0)
    with pytest.raises(RecordError, match="wind-off record taken at 20 m/s"):
        identify_specimen(config, windy, None, excitation, wing=wing)
    dead = np.random.default_rng(0).normal(0.0, 1e-3, off.wrench.shape)
    with pytest.raises(RecordError, match="heave: no force_z_n response above the noise"):
        identify_specimen(
            config, dataclasses.replace(off, wrench=dead), None, excitation, wing=wing
        )
    # a balance whose bending channel reads 30 % high: no wing's factors describe both loads
    miscalibrated = off.wrench.copy()
    miscalibrated[:, 3] *= 1.3
    fit = identify_specimen(
        config, dataclasses.replace(off, wrench=miscalibrated), None, excitation, wing=wing
    )
    with pytest.raises(RecordError, match="does not describe the measured response"):
        check_fit(fit)


def test_a_band_below_the_torsion_mode_leaves_torsion_undetermined(wing: ParametricWing) -> None:
    """Lines up to 15 Hz: the first torsion mode (36 Hz) is not excited; the torsional stiffness
    is refused as not determined, the others are found."""
    config = _rig()
    narrow = dataclasses.replace(EXCITATION, f_max_hz=15.0, n_lines=25)
    excitation, off = _records(config, narrow)
    fit = identify_specimen(config, off, None, excitation, wing=wing)
    with pytest.raises(RecordError, match="torsion not determined by the record"):
        check_fit(fit)


def _run_yaml(tmp_path: Path, **sections: object) -> Path:
    data = yaml.safe_load(DEFAULT_RUN_CONFIG.read_text())
    data["wing"] = str(DEFAULT_RUN_CONFIG.parent / data["wing"])
    data.update(sections)
    path = tmp_path / "run.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


SHORT = ["--f-min", "0.5", "--f-max", "50", "--periods", "4", "--settle", "5"]


def test_cli_writes_a_wing_and_a_run_config_that_load(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    run = _run_yaml(tmp_path, platform={"preset": "servo_hydraulic"}, specimen={"mass_factor": 1.1})
    out = tmp_path / "out"
    code = main(["specimen", "identify", "--config", str(run), *SHORT, "--out", str(out)])
    assert code == 0
    wing = load_beam_config(out / "wing.yaml")
    original = load_run_config(run)
    ratio = wing.segments[0].section.mass_per_length_kg_m / (
        original.wing.segments[0].section.mass_per_length_kg_m
    )
    assert ratio == pytest.approx(1.1, rel=0.01)
    corrected = load_run_config(out / "corrected_run.yaml")
    assert corrected.wing == wing
    assert specimen_config(corrected).wing.segments == specimen_config(original).wing.segments
    summary = json.loads((out / "identify.json").read_text())
    assert summary["parameters"]["mass"]["value"] == pytest.approx(1.1, rel=0.01)
    for name in ("frf_wind_off.png", "frf_wind_on.png", "frequency_response.csv"):
        assert (out / name).stat().st_size > 0, name
    assert "wind off: bending" in capsys.readouterr().out


def test_cli_refuses_an_undetermined_fit_with_exit_code_5(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Lines up to 15 Hz, below the torsion mode: one line naming why, exit code 5; the FRF and
    identify.json are written, the corrected wing and run config are not."""
    run = _run_yaml(tmp_path, platform={"preset": "servo_hydraulic"})
    out = tmp_path / "out"
    narrow = ["--f-min", "0.5", "--f-max", "15", "--lines", "25", "--periods", "4"]
    code = main(
        [
            "specimen",
            "identify",
            "--config",
            str(run),
            *narrow,
            "--wind-off-only",
            "--out",
            str(out),
        ]
    )
    assert code == 5
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "torsion not determined" in err, err
    assert (out / "identify.json").exists() and (out / "frf_wind_off.png").exists()
    assert not (out / "wing.yaml").exists() and not (out / "corrected_run.yaml").exists()


def test_help_explains_the_command(capsys) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit):
        main(["specimen", "identify", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for phrase in ("wind off", "wind on", "wing.yaml", "5 record refused", "--max-uncertainty"):
        assert phrase in text, phrase
