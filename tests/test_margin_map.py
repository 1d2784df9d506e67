"""``simulate margin`` (issue 18, "Margins that mean something" and the "Unknown delay"
acceptance): the largest unknown delay within the tolerance agrees with direct runs, the model
error is applied as documented, and a platform whose delay varies is scanned (it used to crash
``simulate hybrid`` after the loop).

The direct runs are built here from the run config by hand (the platform's delays, the
compensator's platform model), not through the margin code, and judged on
``simulate_hybrid``'s own error against the free flight of the same specimen. Runs are 1 s
(the default gust is over by 0.4 s).
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from sim_core.loop.assumed_platform import AssumedAxis, AssumedPlatform
from sim_core.loop.compensation.config import CompensationConfig
from sim_core.loop.platform_config import PlatformConfig
from sim_core.model.assembly import build_parts
from sim_core.run_config import RunConfig, load_run_config, with_changes
from sim_core.studies.compensated_stability import delay_scan
from sim_core.studies.compensation_table import tunnel_parts
from sim_core.studies.margin_map import error_margin, margin_map
from sim_core.studies.simulation import simulate_freeflight, simulate_hybrid

REPO = Path(__file__).resolve().parent.parent
TOLERANCE = 0.05


@pytest.fixture(scope="module")
def setup():
    config = with_changes(load_run_config(), loop={"duration_s": 1.0})
    return config, build_parts(config), tunnel_parts(config)


def _direct_error(config: RunConfig, parts, tunnel, extra_s: float, axes: tuple[int, ...]):
    """Root-moment normalised peak error of a run with ``extra_s`` more delay on ``axes``, the
    compensator told the rig's nominal values (not the extra delay)."""
    assumed = AssumedPlatform.from_platform(config.platform)
    servos = [
        dataclasses.replace(s, delay_s=s.delay_s + (extra_s if i in axes else 0.0))
        for i, s in enumerate(config.platform.servos())
    ]
    run = dataclasses.replace(
        config,
        platform=dataclasses.replace(config.platform, heave_servo=servos[0], pitch_servo=servos[1]),
        compensation=CompensationConfig(assumed_platform=assumed),
    )
    result = simulate_hybrid(
        run, parts, reference=simulate_freeflight(run, tunnel), tunnel_parts=tunnel
    )
    assert not result.summary["fault"], result.summary["fault"]
    return result.summary["vs_freeflight_moment_x_nm"]["normalized_peak_error"]


@pytest.mark.parametrize(("axes", "columns"), [("both", (0, 1)), ("pitch", (1,))])
def test_largest_unknown_delay_agrees_with_direct_runs_within_1_ms(setup, axes, columns) -> None:
    config, parts, tunnel = setup
    margin = error_margin(config, parts, tunnel, axes=axes, tolerance=TOLERANCE)
    largest = margin["largest_unknown_delay_s"]
    assert largest is not None and margin["within_scan"], margin
    assert margin["resolution_s"] == pytest.approx(0.0005)
    assert round(largest / 0.0005) == pytest.approx(largest / 0.0005, abs=1e-9)
    assert margin["loop_period_s"] == config.loop.period_s  # the config's own loop
    at = _direct_error(config, parts, tunnel, largest, columns)
    above = _direct_error(config, parts, tunnel, largest + 0.0015, columns)
    assert at <= TOLERANCE < above, (largest, at, above)


def _servo_hydraulic_assumed_30_percent_low() -> AssumedPlatform:
    """The servo_hydraulic preset (12 ms, 12 Hz, zeta 0.9) told 30 % low in delay and natural
    frequency, written out by hand."""
    axis = AssumedAxis(delay_s=0.0084, natural_frequency_hz=8.4, damping_ratio=0.9)
    return AssumedPlatform(heave=axis, pitch=axis)


def test_model_error_makes_the_compensators_model_low_as_documented(setup) -> None:
    config, parts, tunnel = setup
    rig = dataclasses.replace(config, platform=PlatformConfig.preset("servo_hydraulic"))
    data = margin_map(
        rig,
        [0.0],
        tunnel_parts=tunnel,
        axes=("both",),
        model_error=0.3,
        max_extra_delay_s=0.004,
    )
    assert data["assumed_delay_s"] == pytest.approx([0.0084, 0.0084])
    assert data["assumed_natural_frequency_hz"] == pytest.approx([8.4, 8.4])
    told = dataclasses.replace(
        rig,
        compensation=CompensationConfig(assumed_platform=_servo_hydraulic_assumed_30_percent_low()),
    )
    result = simulate_hybrid(
        told, parts, reference=simulate_freeflight(told, tunnel), tunnel_parts=tunnel
    )
    direct = result.summary["vs_freeflight_moment_x_nm"]["normalized_peak_error"]
    (case,) = data["cases"]
    assert case["root_moment_normalized_peak_error"][0] == pytest.approx(direct, rel=1e-9)
    assert direct > TOLERANCE  # README: 23 % with the model 30 % wrong
    assert case["error_margin"]["largest_unknown_delay_s"] is None, case["error_margin"]


def _varying_config(tmp_path: Path) -> Path:
    config = yaml.safe_load((REPO / "sim_core" / "data" / "default_run.yaml").read_text())
    platform = config.setdefault("platform", {})
    for servo in ("heave_servo", "pitch_servo"):
        platform.setdefault(servo, {}).update(
            delay_s=0.005, delay_variation_s=0.004, delay_variation_period_s=0.5
        )
    path = tmp_path / "varying.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def test_simulate_hybrid_with_a_varying_delay_writes_its_summary_and_margins(tmp_path) -> None:
    """It exited 2 after the loop: the margin scan set the delay to 0 below the variation."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    out = tmp_path / "out"
    config = str(_varying_config(tmp_path))
    args = ["hybrid", "--config", config, "--duration", "0.5", "--no-plots", "--out", str(out)]
    result = subprocess.run(
        [sys.executable, "-m", "ros_nodes.cli.main", "simulate", *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        env=env,
        cwd=REPO,
    )
    assert result.returncode in (0, 7), result.stderr + result.stdout
    summary = json.loads((out / "latest" / "summary.json").read_text())
    # a varying delay the compensator takes as fixed costs accuracy: exit 7 when the run's own
    # estimate says so (sim_core.run.fidelity), 0 otherwise
    flagged = not summary["fidelity"]["within_tolerance"]
    assert result.returncode == (7 if flagged else 0), result.stdout
    margin = summary["delay_margin"]
    assert margin["known_stable_regions_s"] and margin["unknown_stable_regions_s"], margin
    assert "delay margin with this compensation, unknown delay" in result.stdout


def test_a_delay_scan_takes_a_varying_delay(setup) -> None:
    config, parts, tunnel = setup
    varying = dataclasses.replace(
        config.platform.heave_servo, delay_s=0.005, delay_variation_s=0.004
    )
    platform = dataclasses.replace(config.platform, heave_servo=varying, pitch_servo=varying)
    run = dataclasses.replace(config, platform=platform)
    for extra in (False, True):
        scan = delay_scan(
            run, parts, tunnel_parts=tunnel, max_delay_s=0.01, coarse_step_s=0.005, extra=extra
        )
        assert scan["delay_s"][0] == 0.0 and scan["stable_regions_s"], scan


def test_simulate_margin_cli_maps_the_specimens_it_is_given(tmp_path, setup) -> None:
    """``--specimen-stiffness 1.15``: the wing as built (EI x 1.03, GJ x 0.97, mass x 1.01) with
    its EI and GJ times 1.15 (the result moves by 1e-4 with a one-ulp change of a stiffness, so
    the reference is built in the same order)."""
    from sim_core.studies.compensation_table import wing_as_built

    config, parts, _ = setup
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    args = ["margin", "--duration", "1", "--extra-delays-ms", "0", "--axes", "pitch"]
    args += ["--specimen-stiffness", "1.15", "--max-extra-delay-ms", "2", "--no-plots"]
    args += ["--json", "--out", str(tmp_path)]
    result = subprocess.run(
        [sys.executable, "-m", "ros_nodes.cli.main", "simulate", *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        env=env,
        cwd=REPO,
    )
    assert result.returncode == 0, result.stderr
    data = json.loads((tmp_path / "latest" / "margin.json").read_text())
    (case,) = data["cases"]
    assert case["axes"] == "pitch" and "1.15" in case["specimen"], case
    wing = wing_as_built(wing_as_built(config.wing), bending=1.15, torsion=1.15, mass=1.0)
    specimen = build_parts(dataclasses.replace(config, wing=wing))
    direct = simulate_hybrid(
        config, parts, reference=simulate_freeflight(config, specimen), tunnel_parts=specimen
    )
    expected = direct.summary["vs_freeflight_moment_x_nm"]["normalized_peak_error"]
    assert case["root_moment_normalized_peak_error"][0] == pytest.approx(expected, rel=1e-9)


def test_an_extra_delay_between_two_loop_periods_is_mapped_between_them(setup) -> None:
    """2.5 ms of unknown pitch delay at the 1 ms loop: the platform's fractional delay, whose
    error lies between those of 2 and 3 ms (the error grows with the delay on pitch from 1 ms:
    docs/compensation.md), and the linearised loop agrees it is stable."""
    config, _, tunnel = setup
    data = margin_map(
        config,
        [0.002, 0.0025, 0.003],
        tunnel_parts=tunnel,
        axes=("pitch",),
        max_extra_delay_s=0.004,
    )
    (case,) = data["cases"]
    low, mid, high = case["root_moment_normalized_peak_error"]
    assert low < mid < high, (low, mid, high)
    assert all(case["stable"]), case


def test_a_margin_map_spread_over_a_dask_cluster_is_the_map_of_one_process(setup) -> None:
    """Two worker processes of the embedded cluster compute the same map, bit for bit, in the
    same order (docs/studies.md: results independent of the number of workers)."""
    from argparse import Namespace

    from ros_nodes.cli.cluster import study_mapper

    config, _, tunnel = setup
    options = {"tunnel_parts": tunnel, "axes": ("pitch", "heave"), "max_extra_delay_s": 0.003}
    serial = margin_map(config, [0.0, 0.002], **options)
    with study_mapper(Namespace(workers=2, scheduler=None)) as (mapper, where):
        assert where.startswith("study: 2 workers"), where
        spread = margin_map(config, [0.0, 0.002], mapper=mapper, **options)
    assert spread == serial
