"""``hybrid-tunnel flutter`` on a wing config of any size: keys, values, plots."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest
import yaml

from tests.conftest import uniform_beam


def test_uniform_wing_config_divergence_and_plot(tmp_path):
    # A uniform 1 m wing of 0.2 m chord, elastic axis 0.1 c behind the quarter chord: strip
    # theory divergence q_D = (pi/2)^2 GJ / (e c a L^2) with the default run's lift slope.
    wing = uniform_beam(
        length_m=1.0, gj=20.0, ei_flap=200.0, elastic_axis=0.35, mass_axis=0.35, element_size_m=0.05
    )
    path = tmp_path / "wing.yaml"
    path.write_text(yaml.safe_dump(wing))
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "ros_nodes.cli.main",
            "flutter",
            "--config",
            str(path),
            "--speeds",
            "30:70:2",
            "--json",
            "--plot",
            str(tmp_path / "plots"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    for key in ("flutter_speed_m_s", "flutter_frequency_hz", "divergence_speed_m_s"):
        assert key in data
    a = 2 * math.pi * 7.5 / (2 + math.sqrt(4 + 7.5**2))  # Helmbold, AR 7.5 (default run)
    q_d = (math.pi / 2) ** 2 * 20.0 / (0.1 * 0.2 * 0.2 * a * 1.0**2)
    assert data["divergence_speed_m_s"] == pytest.approx(math.sqrt(2 * q_d / 1.225), rel=5e-3)
    assert (tmp_path / "plots" / "v_g_clamped.png").stat().st_size > 10_000
