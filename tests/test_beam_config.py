"""Beam config validation: each bad file gives one clear error naming field, value, expectation."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from sim_core.errors import ConfigError
from sim_core.structure.beam_config import (
    beam_config_from_mapping,
    default_beam_config_path,
    load_beam_config,
)
from tests.conftest import uniform_beam

THESIS_SEGMENT = {
    "length_m": 0.05,
    "i_yy_m4": 3.04e-10,
    "j_m4": 2.254e-09,
    "i_zz_m4": 5.422e-08,
    "area_m2": 1.011e-03,
    "density_kg_m3": 1178.685,
}


def _with_segment(**changes):
    data = uniform_beam()
    data["segments"][0].update(changes)
    return data


@pytest.mark.parametrize(
    ("data", "fragments"),
    [
        ({**uniform_beam(), "colour": "red"}, ["unknown key 'colour'"]),
        (_with_segment(ei_flap_nm2=-3.0), ["segments[0]", "ei_flap_nm2 = -3.0", "> 0", "N m^2"]),
        (_with_segment(length_m=0), ["segments[0].length_m = 0", "> 0"]),
        (_with_segment(gj_nm2="stiff"), ["gj_nm2 = 'stiff'", "a number"]),
        (_with_segment(ei_lag_nm2=True), ["ei_lag_nm2 = True", "a number"]),
        ({**uniform_beam(), "chord_m": [0.2]}, ["chord_m = [0.2]", "a number"]),
        ({**uniform_beam(), "segments": []}, ["segments = []", "at least one"]),
        ({**uniform_beam(), "segments": "none"}, ["segments = 'none'", "a list"]),
        (
            {**uniform_beam(), "point_inertias": [{"span_m": 5.0, "ixx_kg_m2": 1e-3}]},
            ["point_inertias[0].span_m = 5.0", "<= the beam's span"],
        ),
        (
            {**uniform_beam(), "segments": [dict(THESIS_SEGMENT)]},
            ["segments[0]", "needs the wing's 'material'"],
        ),
        (
            {
                **uniform_beam(),
                "material": {"youngs_modulus_pa": 7.1e10, "shear_modulus_pa": 2.6692e10},
                "segments": [{**THESIS_SEGMENT, "gj_nm2": 3.0}],
            },
            ["mixes thesis-form keys", "direct-form keys"],
        ),
        (
            {k: v for k, v in uniform_beam().items() if k != "chord_m"},
            ["chord_m: missing", "(m)"],
        ),
    ],
)
def test_bad_config_names_field_value_and_expectation(data, fragments):
    with pytest.raises(ConfigError) as info:
        beam_config_from_mapping(data)
    message = str(info.value)
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"


def test_missing_segment_field():
    data = uniform_beam()
    del data["segments"][0]["torsional_inertia_kg_m"]
    with pytest.raises(ConfigError, match=r"segments\[0\]\.torsional_inertia_kg_m: missing"):
        beam_config_from_mapping(data)


def test_thesis_form_converts_with_material():
    data = {
        **uniform_beam(),
        "material": {"youngs_modulus_pa": 7.1e10, "shear_modulus_pa": 2.6692e10},
        "segments": [dict(THESIS_SEGMENT)],
    }
    section = beam_config_from_mapping(data).segments[0].section
    assert section.ei_flap_nm2 == pytest.approx(7.1e10 * 3.04e-10)
    assert section.gj_nm2 == pytest.approx(2.6692e10 * 2.254e-09)
    assert section.mass_per_length_kg_m == pytest.approx(1.011e-03 * 1178.685)
    assert section.torsional_inertia_kg_m == pytest.approx(1178.685 * (3.04e-10 + 5.422e-08))


def test_yaml_exponent_without_dot_is_a_number(tmp_path):
    path = tmp_path / "wing.yaml"
    data = uniform_beam()
    text = yaml.safe_dump(data).replace("ei_flap_nm2: 100.0", "ei_flap_nm2: 1e2")
    assert "1e2" in text
    path.write_text(text)
    assert load_beam_config(path).segments[0].section.ei_flap_nm2 == 100.0


def test_shipped_thesis_wing_loads():
    config = load_beam_config(default_beam_config_path())
    assert len(config.segments) == 4
    assert config.span_m == pytest.approx(0.75)
    assert len(config.point_inertias) == 4


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("name: [unclosed\n", "malformed YAML at line"),
        (yaml.safe_dump({**uniform_beam(), "bogus": 1}), "unknown key 'bogus'"),
        (yaml.safe_dump(_with_segment(ei_flap_nm2=-1.0)), "ei_flap_nm2 = -1.0"),
    ],
)
def test_cli_bad_config_one_line_nonzero_exit(tmp_path, text, fragment):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    result = subprocess.run(
        [sys.executable, "-m", "ros_nodes.cli.main", "beam", "--config", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert str(path) in lines[0] and fragment in lines[0], lines[0]


def test_cli_missing_file(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "ros_nodes.cli.main", "beam", "--config", str(tmp_path / "no.yaml")],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 2 and "cannot read" in result.stderr
    assert "Traceback" not in result.stderr


def test_documented_example_loads(repo):
    text = (repo / "docs" / "beam_config.md").read_text(encoding="utf-8")
    block = text.split("```yaml\n", 1)[1].split("```", 1)[0]
    config = beam_config_from_mapping(yaml.safe_load(block))
    assert config.span_m == pytest.approx(0.75)
    assert config.segments[1].section.flap_rotary_inertia_kg_m == pytest.approx(1e-6)
