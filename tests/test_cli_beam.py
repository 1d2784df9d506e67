"""``hybrid-tunnel beam`` end to end: JSON keys and values, plots, options."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "ros_nodes.cli.main", "beam", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


@pytest.fixture(scope="module")
def report_json():
    result = _run("--json")
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_json_has_the_documented_keys(report_json):
    static = report_json["static"]
    assert static["tip_uz_under_unit_mx_m"] == pytest.approx(1.880e-2, rel=5e-3)
    assert static["tip_twist_under_unit_my_rad"] == pytest.approx(6.107e-2, rel=5e-3)
    assert static["tip_ux_under_unit_mz_m"] == pytest.approx(-8.486e-5, rel=5e-3)
    assert [m["type"] for m in report_json["modes"]] == ["flap", "flap", "torsion", "flap", "lag"]
    assert report_json["modes"][0]["frequency_hz"] == pytest.approx(4.21544, rel=1e-2)
    assert report_json["mass_kg"] == pytest.approx(0.5886, rel=1e-3)
    for key in ("mac_vs_thesis_wing", "mac_vs_thesis_beam"):
        assert len(report_json[key]) == 5 and all(len(row) == 5 for row in report_json[key])


def test_no_point_inertia_changes_the_modes():
    result = _run("--json", "--no-point-inertia")
    assert result.returncode == 0, result.stderr
    modes = json.loads(result.stdout)["modes"]
    assert modes[1]["frequency_hz"] == pytest.approx(27.91, rel=1e-2)  # Table 4.19


def test_text_report_and_plots(tmp_path):
    result = _run("--plot", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert "Static tip response" in result.stdout and "MAC vs thesis 3D wing" in result.stdout
    for name in ("mode_shapes.png", "mac_vs_thesis_wing.png", "mac_vs_thesis_beam.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name


def test_help_explains():
    result = _run("--help")
    assert result.returncode == 0
    assert "--no-point-inertia" in result.stdout and "thesis" in result.stdout
