"""Offline runs: hybrid emulation against free flight, loop stability, bad parameters."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from sim_core.errors import ConfigError, ModelError
from sim_core.loop.platform_config import AxisLimits
from sim_core.run_config import load_run_config, with_changes
from sim_core.studies.loop_stability import ideal_platform, stability_vs_delay
from sim_core.studies.profile import load_profile
from sim_core.studies.simulation import freeflight_reference, simulate_freeflight, simulate_hybrid

GENEROUS = AxisLimits(
    stroke_min=-1.0, stroke_max=1.0, max_velocity=10.0, max_acceleration=1000.0, max_jerk=1e5
)


@pytest.fixture(scope="module")
def config():
    return load_run_config()


@pytest.fixture(scope="module")
def reference(config):
    """The free flight of the wing in the tunnel (the embedded default's specimen, as built)."""
    return freeflight_reference(config)


def test_ideal_hybrid_tracks_free_flight_within_one_percent(config, reference):
    platform = dataclasses.replace(
        ideal_platform(config.platform), heave_limits=GENEROUS, pitch_limits=GENEROUS
    )
    result = simulate_hybrid(dataclasses.replace(config, platform=platform), reference=reference)
    for name in ("heave_m", "pitch_rad", "moment_x_nm"):
        error = result.summary[f"vs_freeflight_{name}"]["normalized_peak_error"]
        assert error < 0.01, f"{name}: peak error {100 * error:.3f} % of the free-flight peak"


def test_default_platform_run_is_bounded_and_reports_its_errors(config, reference):
    result = simulate_hybrid(config, reference=reference)
    summary = result.summary
    assert summary["fault"] is None
    for name in ("heave_m", "pitch_rad", "moment_x_nm"):
        assert np.isfinite(result.columns[name]).all()
        # README: "the hybrid loop with the default platform tracks free flight within 1.6 % of
        # the peaks with the delay compensation (the default)": the documented figure is the
        # bound (the bare loop's is "about 4 %")
        assert 0 < summary[f"vs_freeflight_{name}"]["normalized_peak_error"] <= 0.016
    # J1 is the platform's transport delay (1 ms) plus its servo lag: at least one period
    assert summary["tracking_heave"]["J1_delay_s"] >= 0.9e-3
    # the platform never left its envelope
    lim = config.platform.heave_limits
    assert np.all(np.abs(result.columns["heave_m"]) <= lim.stroke_max)


def test_compensation_makes_the_loop_stable_and_delay_destabilises_it(config):
    plain = stability_vs_delay(
        config,
        max_extra_delay_steps=0,
        inertia_compensation=False,
        platform=ideal_platform(config.platform),
    )
    compensated = stability_vs_delay(config, max_extra_delay_steps=8)
    assert not plain["stable_as_configured"], "naive coupling should be unstable (added mass)"
    assert compensated["stable_as_configured"]
    assert compensated["unstable_from_total_delay_s"] is not None
    assert compensated["unstable_from_total_delay_s"] > 0.001


def test_freeflight_profile_is_within_the_default_platform(config, reference, tmp_path):
    from ros_nodes.cli.simulate_cmd import write_outputs

    write_outputs(reference, config, tmp_path, plots=False)
    profile = load_profile(tmp_path / "profile.csv", config.platform.limits())
    assert profile.n_samples == config.n_steps
    np.testing.assert_array_equal(profile.positions[:, 0], reference.columns["heave_m"])


@pytest.mark.parametrize(
    ("changes", "error", "fragment"),
    [
        ({"flight": {"speed_m_s": -5.0}}, ConfigError, "speed_m_s = -5.0"),
        ({"gust": {"kind": "typhoon"}}, ConfigError, "kind = 'typhoon'"),
        ({"loop": {"duration_s": 0.25}}, ConfigError, "ends at"),
        (
            {
                "loop": {"period_s": 0.002},
                "platform": {
                    "heave_servo": {"delay_s": 0.002},
                    "pitch_servo": {"delay_s": 0.002},
                },
            },
            ModelError,
            "too coarse",
        ),
    ],
)
def test_bad_parameters_give_clear_errors(config, changes, error, fragment):
    with pytest.raises(error, match=fragment):
        simulate_freeflight(with_changes(config, **changes))


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["simulate", "freeflight", "--speed", "-3"], "speed_m_s = -3.0"),
        (["flutter", "--speeds", "30:10:1"], "range is empty"),
        (["simulate", "freeflight", "--duration", "0.2"], "ends at"),
        (["simulate", "hybrid", "--step", "-0.001"], "--step -0.001: conflicts with the config"),
    ],
)
def test_cli_bad_parameters_one_line_no_traceback(args, fragment, tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "ros_nodes.cli.main",
            *args,
            *(["--out", str(tmp_path)] if args[0] == "simulate" else []),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode != 0
    assert "Traceback" not in result.stderr
    assert fragment in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
