"""Issue 13's acceptance figures, offline: the default gust with the tunnel's wing as built,
the compensator's platform model as identification gives it, and the delay margins."""

from __future__ import annotations

import dataclasses

import pytest

from sim_core.config.run_config import load_run_config
from sim_core.loop.compensation.config import CompensationConfig
from sim_core.model.assembly import build_parts
from sim_core.studies.compensated_stability import GROWTH_TOLERANCE, spectral_radius
from sim_core.studies.compensation_table import IDENTIFIED, WRONG, case, rig, tunnel_parts


@pytest.fixture(scope="module")
def setup():
    config = load_run_config()
    return config, build_parts(config), tunnel_parts(config)


def _errors(setup, rig_name, compensation=None, *, faults=False, **scales):
    config, parts, tunnel = setup
    row = case(config, rig_name, compensation=compensation, parts=parts, tunnel=tunnel, **scales)
    assert bool(row["fault"]) == faults, row
    return row


@pytest.mark.parametrize(
    ("rig_name", "bounds"),
    [
        ("servo_hydraulic", {"moment_x_nm": 0.05, "heave_m": 0.05, "pitch_rad": 0.05}),
        ("electric_hexapod", {"moment_x_nm": 0.03, "heave_m": 0.04, "pitch_rad": 0.04}),
        # the bare loop's figures on main: 2.8 % moment, 3.7 % heave, 3.0 % pitch
        ("default", {"moment_x_nm": 0.028, "heave_m": 0.037, "pitch_rad": 0.030}),
    ],
)
def test_compensated_peak_errors_meet_the_bounds(setup, rig_name, bounds) -> None:
    row = _errors(setup, rig_name, **IDENTIFIED)
    for name, bound in bounds.items():
        assert row[name] <= bound, (
            f"{rig_name}: {name} normalised peak error {100 * row[name]:.2f} %, expected "
            f"<= {100 * bound:g} %"
        )


@pytest.mark.parametrize("rig_name", ["electric_hexapod", "servo_hydraulic"])
def test_bare_loop_fails_those_rigs(setup, rig_name) -> None:
    row = _errors(setup, rig_name, compensation=CompensationConfig.off(), faults=True)
    assert row["moment_x_nm"] > 0.3, row
    assert "out of sync" in row["fault"], row  # the synchronisation monitor stops it


def test_a_30_percent_wrong_model_stays_stable_but_loses_sync(setup) -> None:
    """Wrong delay: the wing moves 3.6 ms early or late, which costs accuracy, not stability."""
    config, parts, tunnel = setup
    row = _errors(setup, "servo_hydraulic", **WRONG)
    assert row["moment_x_nm"] > 0.05, row
    platform = rig("servo_hydraulic")
    assumed = CompensationConfig().assumed(platform).scaled(delay=0.7, natural_frequency=0.7)
    wrong = dataclasses.replace(
        config, platform=platform, compensation=CompensationConfig(assumed_platform=assumed)
    )
    radius = spectral_radius(wrong, parts, 0.012, known=False, tunnel_parts=tunnel)
    assert radius <= 1 + GROWTH_TOLERANCE, radius


def test_bare_loop_margin_is_2_ms(setup) -> None:
    """Just below and just above the reported margin of the uncompensated loop."""
    config, parts, tunnel = setup
    bare = dataclasses.replace(config, compensation=CompensationConfig.off())
    assert spectral_radius(bare, parts, 0.002, tunnel_parts=tunnel) <= 1 + GROWTH_TOLERANCE
    assert spectral_radius(bare, parts, 0.003, tunnel_parts=tunnel) > 1 + GROWTH_TOLERANCE


@pytest.mark.parametrize("known", [True, False], ids=["known", "unknown"])
@pytest.mark.parametrize("delay_s", [0.020, 0.050])
def test_compensated_loop_is_stable_beyond_20_ms(setup, known, delay_s) -> None:
    """The compensator told the delay, or still assuming the default 1 ms."""
    config, parts, tunnel = setup
    radius = spectral_radius(config, parts, delay_s, known=known, tunnel_parts=tunnel)
    assert radius <= 1 + GROWTH_TOLERANCE, f"{1000 * delay_s:g} ms: spectral radius {radius}"


def test_tracking_indicator_of_a_lagging_sine_is_minus_pi_a2_sin_phi_per_cycle() -> None:
    import math

    import numpy as np

    from sim_core.run.sync_watchdog import SyncWatchdog

    dt, f_hz, amplitude, lag_s = 1e-3, 2.0, 0.01, 0.01
    monitor = SyncWatchdog(dt, 1)
    setpoint, measured = np.zeros((3, 2)), np.zeros((3, 2))
    w = 2 * math.pi * f_hz
    for k in range(2000):  # four cycles; the setpoint of tick k is wanted at t_(k+1)
        setpoint[0] = amplitude * math.sin(w * (k + 1) * dt)
        measured[0] = amplitude * math.sin(w * (k * dt - lag_s))
        indicator, _ = monitor.step(k * dt, (setpoint, measured))
    expected = -4 * math.pi * amplitude**2 * math.sin(w * lag_s)
    assert indicator[0] == pytest.approx(expected, rel=0.01)


@pytest.mark.parametrize("rig_name", ["electric_hexapod", "servo_hydraulic"])
def test_monitor_flags_the_bare_loop_not_the_compensated_one(setup, rig_name) -> None:
    from sim_core.studies.simulation import simulate_hybrid

    config, parts, tunnel = setup
    for comp, flagged in ((CompensationConfig.off(), True), (CompensationConfig(), False)):
        run = dataclasses.replace(config, platform=rig(rig_name), compensation=comp)
        monitor = simulate_hybrid(run, parts, tunnel_parts=tunnel).summary["compensation"]
        sync = monitor["sync_monitor"]
        times = [sync[k] for k in ("out_of_sync_from_s", "energy_growth_from_s") if sync[k]]
        at = min(times) if times else None  # the first criterion faults and pauses the monitor
        assert (at is not None) == flagged, (comp.enabled, monitor)
        if flagged:  # the gust arrives at 0.2 s
            assert 0.2 < at < 0.5, at


@pytest.mark.parametrize(
    ("rig_name", "bounds"),
    [
        ("servo_hydraulic", {"moment_x_nm": 0.05, "heave_m": 0.05, "pitch_rad": 0.05}),
        ("electric_hexapod", {"moment_x_nm": 0.03, "heave_m": 0.04, "pitch_rad": 0.04}),
    ],
)
def test_the_model_platform_identify_fits_meets_the_bounds(setup, rig_name, bounds) -> None:
    """The lab's way: identify the true platform (the default multisine, offline, with the
    platform's measurement noise) and give the compensator the fitted model, whatever it assumed
    before (issue 13's 30 % wrong start is replaced, not corrected)."""
    from sim_core.loop.platform import Platform
    from sim_core.studies.identify import identify, record_offline
    from sim_core.studies.multisine import ExcitationConfig, design_excitation

    config = setup[0]
    platform = rig(rig_name)
    excitation = design_excitation(ExcitationConfig(), platform.limits(), config.loop.period_s)
    record = record_offline(Platform(platform, config.loop.period_s), excitation)
    model, _ = identify(record, excitation, platform.limits())
    compensation = CompensationConfig(assumed_platform=model)
    row = _errors(setup, rig_name, compensation=compensation)
    for name, bound in bounds.items():
        assert row[name] <= bound, (
            f"{rig_name} with its identified model: {name} normalised peak error "
            f"{100 * row[name]:.2f} %, expected <= {100 * bound:g} %"
        )


def _loop_with_monitor(run, parts, tunnel, **monitor_options):
    """simulate_hybrid's loop with the synchronisation monitor built with ``monitor_options``
    (to leave one criterion alone, or none); returns (loop, when the guard tripped or None)."""
    from sim_core.run.sync_watchdog import SyncWatchdog
    from sim_core.studies.hybrid_loop import HybridLoop

    loop = HybridLoop(run, parts, tunnel_parts=tunnel)
    old = loop.model.watchdog
    loop.model.watchdog = SyncWatchdog(run.loop.period_s, old.lead_periods, **monitor_options)
    guard_at = None
    for k in range(run.n_steps):
        t = k * run.loop.period_s
        loop.tick(t)
        if guard_at is None and loop.guard.fault.startswith("envelope guard"):
            guard_at = t
    return loop, guard_at


NO_TRACKING = {"floor": (float("inf"), float("inf"))}
"""The tracking-error criterion never latches: the energy criterion alone."""
NO_MONITOR = {**NO_TRACKING, "energy_floor": (float("inf"), float("inf"))}


@pytest.mark.parametrize(
    "delay", ["none", "adaptive"], ids=["bare", "adaptive (grows until the guard trips)"]
)
def test_energy_growth_faults_an_unstable_loop_before_the_guard_has_to(setup, delay) -> None:
    """servo_hydraulic, the bare loop (held in a limit cycle by the saturations; the guard never
    trips) and the adaptive scheme (grows until the guard trips at 0.29 s): the energy criterion
    alone faults the run during the gust, before the guard would trip."""
    config, parts, tunnel = setup
    comp = CompensationConfig.off() if delay == "none" else CompensationConfig(delay="adaptive")
    run = dataclasses.replace(config, platform=rig("servo_hydraulic"), compensation=comp)
    unwatched, guard_at = _loop_with_monitor(run, parts, tunnel, **NO_MONITOR)
    assert unwatched.model.watchdog.energy_growth_at_s is None
    watched, _ = _loop_with_monitor(run, parts, tunnel, **NO_TRACKING)
    at = watched.model.watchdog.energy_growth_at_s
    assert at is not None and 0.2 < at < (guard_at or run.loop.duration_s), (at, guard_at)
    assert watched.supervisor.state == "fault", watched.supervisor.reason
    assert "energy growth" in watched.supervisor.reason, watched.supervisor.reason
    assert not watched.guard.fault.startswith("envelope guard"), watched.guard.fault


@pytest.mark.parametrize("rig_name", ["default", "electric_hexapod", "servo_hydraulic"])
def test_energy_growth_leaves_a_stable_compensated_loop_alone(setup, rig_name) -> None:
    config, parts, tunnel = setup
    run = dataclasses.replace(config, platform=rig(rig_name))
    loop, _ = _loop_with_monitor(run, parts, tunnel, **NO_TRACKING)
    assert loop.model.watchdog.energy_growth_at_s is None
    assert loop.supervisor.state == "running", loop.supervisor.reason
