"""Issue 13's acceptance figures, offline: the default gust with the tunnel's wing as built,
the compensator's platform model as identification gives it, and the delay margins."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim_core.loop.compensation.config import CompensationConfig
from sim_core.model.assembly import build_parts
from sim_core.run_config import load_run_config
from sim_core.studies.compensated_stability import (
    GROWTH_TOLERANCE,
    compensated_loop_matrix,
    delay_margin,
    spectral_radius,
    with_delay,
)
from sim_core.studies.compensation_table import (
    ERRORS,
    IDENTIFIED,
    RIGS,
    WRONG,
    case,
    rig,
    tunnel_parts,
)
from sim_core.studies.loop_stability import platform_model
from sim_core.studies.simulation import simulate_freeflight


@pytest.fixture(scope="module")
def setup():
    config = load_run_config()
    return config, build_parts(config), tunnel_parts(config)


def _servo_phase_error_s(servo) -> float:
    """Timing error of a compensator that assumes the servo's natural frequency 5 % low.

    Below its natural frequency a position servo with velocity feedforward ``k_v``,
    ``(w_n^2 + 2 zeta w_n k_v s + k_a s^2) / (s^2 + 2 zeta w_n s + w_n^2)``, lags by
    ``2 zeta (1 - k_v) omega / w_n`` to first order: a delay ``tau_s = 2 zeta (1 - k_v) / w_n``.
    Assumed at ``0.95 w_n`` it is taken as ``tau_s / 0.95``: off by ``tau_s (1 / 0.95 - 1)``."""
    if servo.model == "ideal":
        return 0.0
    lag = 2 * servo.damping_ratio * (1 - servo.velocity_feedforward)
    return lag / (2 * math.pi * servo.natural_frequency_hz) * (1 / 0.95 - 1)


@pytest.fixture(scope="module")
def timing_bounds(setup):
    """Per rig, the normalised peak error each quantity may have: that of the free flight (of the
    wing as built, the runs' reference) seen ``tau`` late, ``max |y(t) - y(t - tau)| / max |y|``
    (for a sine of frequency f: 2 sin(pi f tau), 3.1 % at the gust's 5 Hz and 1 ms). ``tau`` is
    the timing error the compensation cannot remove: one loop period (it times the motion in
    whole periods: the delay rounded to the period, half a period at most, and the drive's linear
    ramp, half a period behind the continuous servo) plus the servo-phase error of a natural
    frequency 5 % off (:func:`_servo_phase_error_s`). An independent calculation, not a former
    output: the free flight is the open-loop LTI model, no hybrid loop in it."""
    config, _, tunnel = setup
    reference = simulate_freeflight(config, tunnel)
    t, period = reference.times_s, config.loop.period_s
    bounds = {}
    for rig_name in RIGS:
        tau = period + max(_servo_phase_error_s(s) for s in rig(rig_name).servos())
        bounds[rig_name] = {}
        for name in ERRORS:
            y = reference.columns[name]
            late = np.interp(t - tau, t, y, left=0.0)
            bounds[rig_name][name] = float(np.max(np.abs(y - late)) / np.max(np.abs(y)))
    return bounds


def test_the_timing_bound_of_the_root_moment_is_the_sine_s_at_the_gust_frequency(
    timing_bounds,
) -> None:
    """The default rig's moment bound against the closed form 2 sin(pi f tau): the 1-cosine gust
    of 0.2 s is a 5 Hz bump, the moment's dominant line; tau = 1 ms: 3.14 % (within 10 %)."""
    assert timing_bounds["default"]["moment_x_nm"] == pytest.approx(
        2 * math.sin(math.pi * 5.0 * 1e-3), rel=0.1
    )


def _errors(setup, rig_name, compensation=None, *, faults=False, **scales):
    config, parts, tunnel = setup
    row = case(config, rig_name, compensation=compensation, parts=parts, tunnel=tunnel, **scales)
    assert bool(row["fault"]) == faults, row
    return row


@pytest.mark.parametrize("rig_name", ["servo_hydraulic", "electric_hexapod", "default"])
def test_compensated_peak_errors_meet_the_bounds(setup, timing_bounds, rig_name) -> None:
    """The compensator told the rig as identification gives it (IDENTIFIED): each normalised peak
    error within what the timing error it cannot remove costs the free flight (timing_bounds)."""
    row = _errors(setup, rig_name, **IDENTIFIED)
    for name, bound in timing_bounds[rig_name].items():
        assert row[name] <= bound, (
            f"{rig_name}: {name} normalised peak error {100 * row[name]:.2f} %, expected "
            f"<= {100 * bound:.2f} % (the free flight one period and the servo-phase error late)"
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


def _critical_delay_s(config, parts, tunnel) -> float:
    """The smallest delay at which the loop's characteristic roots reach the unit circle, by the
    frequency-domain method (the loop broken at the platform's input, as for a Nyquist plot).

    With the platform delay-free, the loop is ``u -> L(z) u`` (u: the command, 6 components);
    a delay of ``tau`` on every component closes it as ``det(I - e^{-j omega tau} L) = 0`` on
    the unit circle ``z = e^{j omega T}``: a root crosses at ``omega`` when an eigenvalue
    ``lambda`` of ``L`` has ``|lambda| = 1``, for ``tau = arg(lambda) / omega (mod 2 pi /
    omega)``. A delay adds the phase ``omega tau`` and nothing else; the smallest such ``tau``
    over the crossings is the loop's delay margin (a continuous delay), independent of the
    eigenvalue scan over whole periods that the code reports."""
    period = config.loop.period_s
    free = with_delay(config.platform, 0.0)
    closed = compensated_loop_matrix(config, parts, true_platform=free, tunnel_parts=tunnel)
    plant = platform_model(free, period)
    n, n_p = closed.shape[0], plant.n_states
    own = slice(n - n_p, n)  # the platform's states come last
    a_open = closed.copy()
    a_open[own, :] = 0.0
    a_open[own, own] = plant.a
    b_open = np.zeros((n, 6))
    b_open[own] = plant.b
    c_open = np.linalg.lstsq(b_open, closed - a_open, rcond=None)[0]  # closed = open + B C
    assert np.allclose(b_open @ c_open, closed - a_open, atol=1e-8)
    identity = np.eye(n)

    def eigenvalues(omega: float) -> np.ndarray:
        z = np.exp(1j * omega * period)
        return np.linalg.eigvals(c_open @ np.linalg.solve(z * identity - a_open, b_open))

    def sign(omega: float) -> float:  # changes when one |lambda| crosses 1
        return float(np.sign(np.prod(np.abs(eigenvalues(omega)) - 1.0)))

    omegas = 2 * np.pi * np.geomspace(0.05, 0.499 / period, 2000)
    signs = [sign(w) for w in omegas]
    delays = []
    for i in np.flatnonzero(np.diff(signs)):
        low, high = omegas[i], omegas[i + 1]
        for _ in range(50):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if sign(middle) == signs[i] else (low, middle)
        lam = eigenvalues(low)
        crossing = lam[np.argmin(np.abs(np.abs(lam) - 1.0))]
        delays.append(float(np.angle(crossing) % (2 * np.pi)) / low)
    return min(delays)


def test_bare_loop_margin_is_the_critical_delay_in_whole_periods(setup) -> None:
    """The uncompensated loop's margin reported in whole periods (README: bare 2 ms, unstable
    from 3 ms) against the critical delay found in the frequency domain (_critical_delay_s):
    the eigenvalue scan is stable at the last whole period below it and unstable one above."""
    config, parts, tunnel = setup
    bare = dataclasses.replace(config, compensation=CompensationConfig.off())
    period = config.loop.period_s
    assert spectral_radius(bare, parts, 0.0, tunnel_parts=tunnel) <= 1 + GROWTH_TOLERANCE
    critical = _critical_delay_s(bare, parts, tunnel)
    below = math.floor(critical / period) * period
    assert spectral_radius(bare, parts, below, tunnel_parts=tunnel) <= 1 + GROWTH_TOLERANCE
    above = below + period
    assert spectral_radius(bare, parts, above, tunnel_parts=tunnel) > 1 + GROWTH_TOLERANCE
    margin = delay_margin(bare, parts, tunnel_parts=tunnel)
    assert margin["delay_margin_s"] == pytest.approx(below), (critical, margin)


@pytest.mark.parametrize("known", [True, False], ids=["known", "unknown"])
@pytest.mark.parametrize("delay_s", [0.020, 0.050])
def test_compensated_loop_is_stable_beyond_20_ms(setup, known, delay_s) -> None:
    """The compensator told the delay, or still assuming the default 1 ms."""
    config, parts, tunnel = setup
    radius = spectral_radius(config, parts, delay_s, known=known, tunnel_parts=tunnel)
    assert radius <= 1 + GROWTH_TOLERANCE, f"{1000 * delay_s:g} ms: spectral radius {radius}"


def test_tracking_indicator_of_a_lagging_sine_is_minus_pi_a2_sin_phi_per_cycle() -> None:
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


@pytest.mark.parametrize("rig_name", ["servo_hydraulic", "electric_hexapod"])
def test_the_model_platform_identify_fits_meets_the_bounds(setup, timing_bounds, rig_name) -> None:
    """The lab's way: identify the true platform (the default multisine, offline, with the
    platform's measurement noise) and give the compensator the fitted model, whatever it assumed
    before (issue 13's 30 % wrong start is replaced, not corrected). The bounds are IDENTIFIED's
    (timing_bounds): identification finds the delay within half a period and the natural
    frequency within 5 % (tests/test_identify.py), the budget those bounds allow."""
    from sim_core.loop.simulated_platform import Platform
    from sim_core.studies.identify import identify, record_offline
    from sim_core.studies.multisine import ExcitationConfig, design_excitation

    config = setup[0]
    platform = rig(rig_name)
    excitation = design_excitation(ExcitationConfig(), platform.limits(), config.loop.period_s)
    record = record_offline(Platform(platform, config.loop.period_s), excitation)
    model, _ = identify(record, excitation, platform.limits())
    compensation = CompensationConfig(assumed_platform=model)
    row = _errors(setup, rig_name, compensation=compensation)
    for name, bound in timing_bounds[rig_name].items():
        assert row[name] <= bound, (
            f"{rig_name} with its identified model: {name} normalised peak error "
            f"{100 * row[name]:.2f} %, expected <= {100 * bound:.2f} %"
        )


def _loop_with_monitor(run, parts, tunnel, **monitor_options):
    """simulate_hybrid's loop with the synchronisation monitor built with ``monitor_options``
    (to leave one criterion alone, or none) and without the fidelity estimate's fault bound (a
    backstop of its own); returns (loop, when the guard tripped or None)."""
    from sim_core.run.sync_watchdog import SyncWatchdog
    from sim_core.studies.hybrid_loop import HybridLoop

    loop = HybridLoop(run, parts, tunnel_parts=tunnel)
    old = loop.model.watchdog
    loop.model.watchdog = SyncWatchdog(run.loop.period_s, old.lead_periods, **monitor_options)
    loop.model.fidelity = None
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


def test_energy_growth_faults_an_unstable_loop_before_the_guard_has_to(setup) -> None:
    """servo_hydraulic, the bare loop (held in a limit cycle by the saturations; the guard never
    trips): the energy criterion alone faults the run during the gust, before the guard would
    trip."""
    config, parts, tunnel = setup
    comp = CompensationConfig.off()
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
