"""The reported delay margins checked in the time domain (issue 13: "a test that runs the loop
just below and just above the reported margin").

The margins are what ``simulate hybrid`` reports (:func:`ros_nodes.cli.simulate_cmd.
compensated_margins`, the linearised loop's eigenvalues, the tunnel's wing as built); the checks
are runs of ``simulate_hybrid`` (the nonlinear loop, ruckig, saturations), judged on their own
time histories: the root bending moment's oscillation (the moment minus its 50 ms moving mean)
over consecutive half-second windows after the gust, which decays when the loop is stable and
grows when it is not. The platform is the default one without measurement noise, so that a
decaying oscillation is not held up by the noise it would otherwise be driven by (the linear
analysis has no noise either).

- With the delay known to the compensator the scan finds no unstable delay: the report says
  "beyond 50 ms (the scan's end)" and a run at the scan's end decays.
- The bare loop's margin is finite (2 ms, unstable from 3 ms, the issue's "today's 3 ms"): a run
  at the margin decays, a run one period above it grows.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim_core.loop.compensation.config import CompensationConfig
from sim_core.model.assembly import build_parts
from sim_core.run_config import RunConfig, load_run_config, with_changes
from sim_core.studies.compensated_stability import with_delay
from sim_core.studies.compensation_table import tunnel_parts
from sim_core.studies.simulation import simulate_hybrid

WINDOWS_S = (1.0, 1.5, 2.0, 2.45)
"""Starts of the half-second windows judged, after the gust (0.2-0.4 s) and its first ring."""


@pytest.fixture(scope="module")
def config() -> RunConfig:
    c = with_changes(load_run_config(), loop={"duration_s": 2.95})
    return dataclasses.replace(c, platform=c.platform.noise_free())


@pytest.fixture(scope="module")
def parts(config):
    return build_parts(config), tunnel_parts(config)


def _oscillation(config: RunConfig, parts, delay_s: float) -> np.ndarray:
    """RMS of the root moment's oscillation per window of a run behind ``delay_s`` (the
    compensator, if any, told it: its assumed platform is the platform config's)."""
    model, tunnel = parts
    run = dataclasses.replace(config, platform=with_delay(config.platform, delay_s))
    result = simulate_hybrid(run, model, tunnel_parts=tunnel)
    assert result.summary["final_state"] == "running", result.summary["reason"]
    moment, t = result.columns["moment_x_nm"], result.times_s
    ring = moment - np.convolve(moment, np.ones(50) / 50, mode="same")
    return np.array(
        [np.sqrt(np.mean(ring[(t >= a) & (t < a + 0.5)] ** 2)) for a in WINDOWS_S], dtype=float
    )


def test_compensated_margin_is_beyond_the_scan_and_a_run_at_its_end_decays(config, parts) -> None:
    from ros_nodes.cli.simulate_cmd import compensated_margins, format_summary

    margins = compensated_margins(config)
    assert margins["known_stable_over_scan"], margins
    summary = {"duration_s": 2.95, "speed_m_s": 20.0, "gust": "1-cosine", "delay_margin": margins}
    text = format_summary("hybrid", summary, "out")
    scan_ms = 1000 * margins["scan_max_s"]
    assert f"known delay: beyond {scan_ms:g} ms (the scan's end)" in text, text
    rms = _oscillation(config, parts, margins["scan_max_s"])
    assert np.all(np.diff(rms) < 0) and rms[-1] < 0.1 * rms[0], rms


def test_bare_loop_decays_at_its_margin_and_grows_one_period_above(config, parts) -> None:
    from ros_nodes.cli.simulate_cmd import compensated_margins

    bare = dataclasses.replace(config, compensation=CompensationConfig.off())
    margins = compensated_margins(bare)
    assert not margins["known_stable_over_scan"], margins
    margin_s = margins["known_delay_s"]
    assert margin_s == pytest.approx(0.002), margins  # the "unstable from 3 ms"
    below = _oscillation(bare, parts, margin_s)
    assert np.all(np.diff(below) < 0) and below[-1] < 0.2 * below[0], below
    above = _oscillation(bare, parts, margin_s + config.loop.period_s)
    assert np.all(np.diff(above) > 0) and above[-1] > 1.1 * above[0], above
