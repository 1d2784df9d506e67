"""The synchronisation monitor watches the closed loop only: a platform that brakes while the
model's target goes on is the loop opened by the supervisor, not a loop out of sync."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim_core.run.sync_watchdog import SyncStatus, SyncWatchdog

DT, F_HZ, AMPLITUDE = 1e-3, 2.0, 0.01


def _run(pause_at_s: float | None, stop_at_s: float = 0.5, end_s: float = 1.5) -> SyncWatchdog:
    """Target: a 2 Hz sine throughout; platform: follows it exactly, then holds from stop_at_s."""
    monitor = SyncWatchdog(DT, 1)
    target, measured = np.zeros((3, 2)), np.zeros((3, 2))
    held = 0.0
    for k in range(round(end_s / DT)):
        t = k * DT
        target[0] = AMPLITUDE * math.sin(2 * math.pi * F_HZ * (t + DT))
        if t < stop_at_s:
            held = AMPLITUDE * math.sin(2 * math.pi * F_HZ * t)
        measured[0] = held
        if pause_at_s is not None and t >= pause_at_s:
            monitor.pause()
        monitor.step(t, (target, measured))
    return monitor


def test_a_platform_stopped_under_a_moving_target_is_out_of_sync_when_the_loop_is_closed() -> None:
    monitor = _run(pause_at_s=None)
    assert monitor.out_of_sync_at_s is not None
    # three 50 ms windows of error beyond 20 % of the motion after the stop at 0.5 s
    assert 0.5 < monitor.out_of_sync_at_s <= 0.5 + 4 * 0.05 + 1e-9


def test_a_paused_monitor_ignores_the_stop() -> None:
    monitor = _run(pause_at_s=0.5)
    assert monitor.out_of_sync_at_s is None


def test_resume_starts_fresh_windows_and_watches_again() -> None:
    monitor = SyncWatchdog(DT, 1)
    target, measured = np.zeros((3, 2)), np.zeros((3, 2))
    target[0] = 0.01  # far from the measured 0: out of sync in 3 windows if watched
    monitor.pause()
    for k in range(500):
        assert monitor.step(k * DT, (target, measured))[1] == SyncStatus.OK
    monitor.resume()
    status = SyncStatus.OK
    k = 500
    while status == SyncStatus.OK and k < 1000:
        status = monitor.step(k * DT, (target, measured))[1]
        k += 1
    assert status == SyncStatus.OUT_OF_SYNC
    assert monitor.out_of_sync_at_s == pytest.approx(0.5 + 3 * 0.05 - DT, abs=1.5 * DT)


@pytest.mark.parametrize("rig_name", ["default", "electric_hexapod"])
def test_a_stop_mid_gust_ends_done_not_out_of_sync(rig_name: str) -> None:
    """The supervisor's stop at the gust's peak opens the loop: the platform brakes and returns
    to neutral while the model's target moves on; the run ends done, the monitor stays quiet."""
    from sim_core.loop.platform_config import PlatformConfig
    from sim_core.run_config import load_run_config, with_changes
    from sim_core.studies.simulation import simulate_hybrid

    config = with_changes(load_run_config(), loop={"duration_s": 1.5}, faults={"stop_at_s": 0.3})
    config = dataclasses.replace(config, platform=PlatformConfig.preset(rig_name))
    summary = simulate_hybrid(config).summary
    assert summary["states"][-2:] == ["stopping", "done"], summary["states"]
    sync = summary["compensation"]["sync_monitor"]
    assert sync["out_of_sync_from_s"] is None and sync["energy_growth_from_s"] is None, summary


def _lagging_sine(
    f_hz: float, lag_deg: float, seconds: float = 0.6, nan_ticks: tuple[int, ...] = ()
) -> SyncWatchdog:
    """The platform follows a sine of ``f_hz`` lagging by ``lag_deg``, on the heave axis; at
    ``nan_ticks`` the measured state is NaN."""
    monitor = SyncWatchdog(DT, 1)
    setpoint, measured = np.zeros((3, 2)), np.zeros((3, 2))
    w, phi = 2 * math.pi * f_hz, math.radians(lag_deg)
    for k in range(round(seconds / DT)):  # the setpoint of tick k is wanted at t_(k+1)
        setpoint[0, 0] = AMPLITUDE * math.sin(w * (k + 1) * DT)
        measured[0, 0] = math.nan if k in nan_ticks else AMPLITUDE * math.sin(w * k * DT - phi)
        monitor.step(k * DT, (setpoint, measured))
    return monitor


@pytest.mark.parametrize(("lag_deg", "grows"), [(5.0, False), (30.0, True)])
def test_a_nan_measured_state_leaves_the_monitor_watching(lag_deg: float, grows: bool) -> None:
    """A NaN measured state (refused upstream) is a tick not watched: the indicator stays finite
    and the energy measure stays sin(phi) (one tick in 450 missing), growth is still caught."""
    monitor = _lagging_sine(10.0, lag_deg, nan_ticks=(100, 101, 250))
    assert np.isfinite(monitor.tracking_indicator).all(), monitor.tracking_indicator
    assert monitor.energy_lag[0] == pytest.approx(math.sin(math.radians(lag_deg)), rel=0.02)
    assert (monitor.energy_growth_at_s is not None) == grows


@pytest.mark.parametrize("f_hz", [10 / 3, 10.0, 20.0])
@pytest.mark.parametrize("lag_deg", [5.0, 30.0, 60.0])
def test_energy_lag_of_a_lagging_sine_is_sin_phi(f_hz: float, lag_deg: float) -> None:
    """-dTI/dt = A^2 omega sin(phi) / 2 and sqrt(<w^2> <w'^2>) = A^2 omega / 2 (whole half
    cycles in the three 50 ms windows): the measure is sin(phi) at any amplitude and frequency."""
    monitor = _lagging_sine(f_hz, lag_deg)
    assert monitor.energy_lag[0] == pytest.approx(math.sin(math.radians(lag_deg)), rel=0.01)
    seconds = round(0.6 / DT) * DT
    w = 2 * math.pi * f_hz
    expected = -(AMPLITUDE**2) * w * math.sin(math.radians(lag_deg)) / 2 * seconds
    assert monitor.tracking_indicator[0] == pytest.approx(expected, rel=0.01)


@pytest.mark.parametrize(("lag_deg", "grows"), [(5.0, False), (10.0, False), (30.0, True)])
def test_energy_growth_latches_beyond_the_lag_of_its_ratio(lag_deg: float, grows: bool) -> None:
    """energy_ratio 0.25: sin(phi) > 0.25 (phi > 14.5 deg) latches after three windows (0.15 s),
    never below (the tracking error, 2 sin(phi / 2) of the motion, latches too beyond 11.5 deg)."""
    monitor = _lagging_sine(10.0, lag_deg)
    if grows:
        assert monitor.energy_growth_at_s == pytest.approx(0.15 - DT, abs=1.5 * DT)
        assert monitor.status == SyncStatus.ENERGY_GROWTH
    else:
        assert monitor.energy_growth_at_s is None
        assert monitor.out_of_sync_at_s is None
        assert monitor.status == SyncStatus.OK


def test_a_leading_platform_feeds_no_energy() -> None:
    monitor = _lagging_sine(10.0, -30.0)
    assert monitor.energy_lag[0] == pytest.approx(-0.5, rel=0.01)
    assert monitor.energy_growth_at_s is None


def test_values_name_each_axis_of_the_three_figures() -> None:
    monitor = SyncWatchdog(DT, 1)
    monitor.tracking_indicator[:] = (1.0, 2.0)
    monitor.rms_error[:] = (3.0, 4.0)
    monitor.energy_lag[:] = (5.0, 6.0)
    assert monitor.values() == {
        "tracking_indicator_heave_m2": 1.0,
        "tracking_indicator_pitch_rad2": 2.0,
        "tracking_rms_error_heave_m": 3.0,
        "tracking_rms_error_pitch_rad": 4.0,
        "energy_lag_heave": 5.0,
        "energy_lag_pitch": 6.0,
    }


def _scaled_sine(ratio: float, amplitude: float = AMPLITUDE, seconds: float = 0.6) -> SyncWatchdog:
    """The platform in phase with a 10 Hz sine but short of it by ``ratio`` of its amplitude
    (heave): the tracking error is ``ratio`` times the wanted motion at every tick, so its RMS
    over any window is exactly ``ratio`` times the wanted RMS, and no energy is fed (no lag);
    each 50 ms window is half a cycle, whose RMS is A / sqrt 2."""
    monitor = SyncWatchdog(DT, 1)
    setpoint, measured = np.zeros((3, 2)), np.zeros((3, 2))
    w = 2 * math.pi * 10.0
    for k in range(round(seconds / DT)):  # the setpoint of tick k is wanted at t_(k+1)
        setpoint[0, 0] = amplitude * math.sin(w * (k + 1) * DT)
        measured[0, 0] = (1 - ratio) * amplitude * math.sin(w * k * DT)
        monitor.step(k * DT, (setpoint, measured))
    return monitor


@pytest.mark.parametrize(("ratio", "out_of_sync"), [(0.19, False), (0.21, True)])
def test_out_of_sync_latches_just_beyond_20_percent_of_the_motion(
    ratio: float, out_of_sync: bool
) -> None:
    """The documented threshold (docs/compensation.md: the RMS tracking error beyond 20 % of the
    RMS wanted motion, three 50 ms windows in a row), just either side of it."""
    monitor = _scaled_sine(ratio)
    assert monitor.energy_growth_at_s is None
    if out_of_sync:
        assert monitor.out_of_sync_at_s == pytest.approx(0.15 - DT, abs=1.5 * DT)
        assert monitor.reason() == "tracking error beyond 20 % of the motion"
    else:
        assert monitor.out_of_sync_at_s is None, monitor.rms_error
        assert monitor.status == SyncStatus.OK


@pytest.mark.parametrize(("rms_error_m", "out_of_sync"), [(0.9e-4, False), (1.1e-4, True)])
def test_out_of_sync_needs_an_error_beyond_its_floor_of_0_1_mm(
    rms_error_m: float, out_of_sync: bool
) -> None:
    """Half the motion missing (far beyond 20 %), but an RMS error just either side of the
    documented floor of 0.1 mm: a sine of amplitude A short by half has RMS error A / (2 sqrt 2)
    over each half cycle."""
    monitor = _scaled_sine(0.5, amplitude=2 * math.sqrt(2) * rms_error_m)
    assert (monitor.out_of_sync_at_s is not None) == out_of_sync, monitor.rms_error


@pytest.mark.parametrize(("lag_deg", "grows"), [(13.5, False), (15.5, True)])
def test_energy_growth_latches_just_beyond_a_lag_of_14_5_deg(lag_deg: float, grows: bool) -> None:
    """energy_ratio 0.25 is a lag of asin(0.25) = 14.48 deg (docs/compensation.md): a sine
    lagging by 13.5 deg (sin 0.233) never latches the energy criterion, one lagging by 15.5 deg
    (sin 0.267) does, after three windows."""
    monitor = _lagging_sine(10.0, lag_deg)
    if grows:
        assert monitor.energy_growth_at_s == pytest.approx(0.15 - DT, abs=1.5 * DT)
    else:
        assert monitor.energy_growth_at_s is None, monitor.energy_lag


@pytest.mark.parametrize(("leads", "in_sync"), [((2, 7), True), ((7, 2), False)])
def test_each_axis_is_compared_with_the_setpoint_of_its_own_lead(leads, in_sync) -> None:
    """A platform whose heave answers 2 ticks after the setpoint and whose pitch 7 ticks after
    (unequal delays): watched with leads (2, 7) it is in sync to the last bit (zero tracking
    error); with the leads swapped each axis is compared with the wrong setpoint: a 5-tick lag of
    a 2 Hz sine of 10 mm, an RMS error of 2 sin(pi f 5 T) A / sqrt(2) = 0.44 mm over a whole
    cycle (windows of one cycle here; the last one, 0.5-1 s, after the start)."""
    monitor = SyncWatchdog(DT, leads, window_s=0.5)
    setpoint, measured = np.zeros((3, 2)), np.zeros((3, 2))
    w = 2 * math.pi * F_HZ
    history = []
    for k in range(1000):
        value = AMPLITUDE * math.sin(w * k * DT)
        history.append(value)
        setpoint[0] = value
        measured[0, 0] = history[k - 2] if k >= 2 else 0.0
        measured[0, 1] = history[k - 7] if k >= 7 else 0.0
        monitor.step(k * DT, (setpoint, measured))
    expected = 0.0 if in_sync else 2 * math.sin(math.pi * F_HZ * 5 * DT) * AMPLITUDE / math.sqrt(2)
    assert monitor.rms_error == pytest.approx([expected, expected], rel=1e-3, abs=1e-12)
