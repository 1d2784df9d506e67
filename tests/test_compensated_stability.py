"""The linearised compensated loop (issue 18, "Margins that mean something") against
independent calculations:

- its growth rate and frequency against the time-domain run of the same loop (the nonlinear
  ``simulate_hybrid``: ruckig, the stages, the platform) while the oscillation is still small:
  a specimen 15 % stiffer than its model on servo_hydraulic, unstable (the issue's case);
- a horizon shorter by ``m`` periods on one axis (the target ``m`` periods late) is, in the
  loop, the same as ``m`` periods more of that axis's transport delay: two pure delays in
  series on one path;
- the stable regions of a scan whose boundaries bisection found are exact to a period.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim_core.loop.compensation.config import CompensationConfig
from sim_core.loop.platform_config import PlatformConfig
from sim_core.model.assembly import build_parts
from sim_core.run_config import load_run_config, with_changes
from sim_core.studies.compensated_stability import (
    GROWTH_TOLERANCE,
    compensated_loop_matrix,
    delay_scan,
    spectral_radius,
    stable_regions,
    with_delays,
)
from sim_core.studies.compensation_table import wing_as_built
from sim_core.studies.loop_stability import _growth
from sim_core.studies.simulation import simulate_hybrid


@pytest.fixture(scope="module")
def setup():
    config = with_changes(load_run_config(), loop={"duration_s": 1.2})
    rig = dataclasses.replace(
        config, platform=PlatformConfig.preset("servo_hydraulic").noise_free()
    )
    stiff_wing = wing_as_built(config.wing, bending=1.15, torsion=1.15, mass=1.0)
    stiff = build_parts(dataclasses.replace(config, wing=stiff_wing))
    return rig, build_parts(config), stiff


def test_growth_rate_and_frequency_match_a_time_domain_run(setup) -> None:
    rig, parts, stiff = setup
    a = compensated_loop_matrix(rig, parts, true_platform=rig.platform, tunnel_parts=stiff)
    radius, frequency = _growth(a, rig.loop.period_s)
    sigma = np.log(radius) / rig.loop.period_s  # 1/s
    assert sigma > 1.0, sigma  # unstable: the stiffer wing
    result = simulate_hybrid(rig, parts, tunnel_parts=stiff)
    t, moment = result.times_s, result.columns["moment_x_nm"]
    # the oscillation about a 38 ms moving mean, RMS over 0.1 s windows while it is still small
    ring = moment - np.convolve(moment, np.ones(38) / 38, mode="same")
    starts = np.arange(0.6, 1.05, 0.1)
    rms = np.array([np.sqrt(np.mean(ring[(t >= s) & (t < s + 0.1)] ** 2)) for s in starts])
    measured = np.polyfit(starts + 0.05, np.log(rms), 1)[0]
    assert measured == pytest.approx(sigma, rel=0.15), (measured, sigma)
    window = (t >= 0.6) & (t < 1.1)
    signs = np.signbit(ring[window])
    crossings = np.count_nonzero(signs[1:] != signs[:-1])
    assert crossings / (2 * 0.5) == pytest.approx(frequency, rel=0.1), (crossings, frequency)


def test_a_shorter_horizon_on_one_axis_is_that_axis_delayed_more(setup) -> None:
    rig, parts, stiff = setup
    n = round(0.012 / rig.loop.period_s)
    short = compensated_loop_matrix(
        rig, parts, true_platform=rig.platform, tunnel_parts=stiff, horizon_periods=(n + 1, n - 3)
    )
    later = with_delays(rig.platform, (None, 0.016))
    longer = compensated_loop_matrix(
        rig, parts, true_platform=later, tunnel_parts=stiff, horizon_periods=(n + 1, n + 1)
    )
    equal = compensated_loop_matrix(
        rig, parts, true_platform=rig.platform, tunnel_parts=stiff, horizon_periods=(n + 1, n + 1)
    )
    dt = rig.loop.period_s
    r_short, r_longer, r_equal = (_growth(m, dt)[0] for m in (short, longer, equal))
    assert r_short == pytest.approx(r_longer, abs=1e-9)
    assert abs(r_short - r_equal) > 1e-5  # the horizon moves the loop's growth


def test_the_assumed_delay_enters_the_loop(setup) -> None:
    """The issue: "known" and "unknown" gave identical matrices. The extrapolation uses the
    assumed delay; the prediction's horizon does per axis."""
    rig, parts, stiff = setup
    true = with_delays(rig.platform, (0.02, 0.02))
    extrapolation = dataclasses.replace(rig, compensation=CompensationConfig(delay="extrapolation"))
    known = spectral_radius(extrapolation, parts, 0.02, known=True, tunnel_parts=stiff)
    unknown = spectral_radius(extrapolation, parts, 0.02, known=False, tunnel_parts=stiff)
    assert known != pytest.approx(unknown, abs=1e-6), (known, unknown)
    a = compensated_loop_matrix(rig, parts, true_platform=true, horizon_periods=(21, 21))
    b = compensated_loop_matrix(rig, parts, true_platform=true, horizon_periods=(21, 13))
    assert a.shape != b.shape or not np.array_equal(a, b)


def test_stable_regions_are_the_runs_of_stable_entries() -> None:
    periods = [0, 1, 2, 5, 6, 9, 10]
    stable = [True, True, False, True, True, False, True]
    assert stable_regions(periods, stable) == [(0, 1), (5, 6), (10, 10)]
    assert stable_regions([0, 5], [False, False]) == []


def test_the_bare_loops_regions_end_at_exact_boundaries(setup) -> None:
    """The bare default loop: stable to 2 ms, unstable from 3 ms (README), and the map is not
    monotonic; every region's end is stable and the period beyond it unstable."""
    config = load_run_config()
    bare = dataclasses.replace(config, compensation=CompensationConfig.off())
    parts = build_parts(config)
    scan = delay_scan(bare, parts, max_delay_s=0.04, coarse_step_s=0.005)
    assert scan["delay_margin_s"] == pytest.approx(0.002)
    dt = config.loop.period_s
    for low, high in scan["stable_regions_s"]:
        for edge, outside in ((low, low - dt), (high, high + dt)):
            assert spectral_radius(bare, parts, edge) <= 1 + GROWTH_TOLERANCE
            if 0 <= outside <= 0.04:
                assert spectral_radius(bare, parts, outside) > 1 + GROWTH_TOLERANCE
