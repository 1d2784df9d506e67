"""Watchdog detectors (sim_core.run.watchdog): each trips on its condition, names it, and
latches."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.errors import ConfigError
from sim_core.loop.platform_config import AxisLimits
from sim_core.loop.setpoints import ENVELOPE_RTOL
from sim_core.loop.stop import StopTrajectory, worst_case_stop_s
from sim_core.run.timebase import NS_PER_S
from sim_core.run.watchdog import (
    DivergenceWatchdog,
    OverrunWatchdog,
    StaleWatchdog,
    TrackingWatchdog,
    target_violation,
)

MS = 1_000_000
LIMITS = (AxisLimits.heave_default(), AxisLimits.pitch_default())


def test_stale_trips_after_the_timeout_not_before_and_latches() -> None:
    watchdog = StaleWatchdog("/balance/wrench", 0.005)
    assert watchdog.check(10**12) is None, "a disarmed watchdog must not trip"
    watchdog.arm(0)
    for t in range(0, 50 * MS, MS):
        watchdog.feed(t)
        assert watchdog.check(t + 5 * MS) is None, f"tripped at {t} ns with fresh input"
    trip = watchdog.check(49 * MS + 5 * MS + 1)
    assert trip is not None and trip.watchdog == "stale"
    assert "/balance/wrench" in trip.message and "timeout 0.005 s" in trip.message
    watchdog.feed(60 * MS)
    assert watchdog.check(60 * MS) is trip, "a trip must latch until reset or re-arm"
    watchdog.arm(100 * MS)
    assert watchdog.check(104 * MS) is None


def test_stale_trips_when_nothing_ever_came() -> None:
    watchdog = StaleWatchdog("x", 0.1)
    watchdog.arm(0)
    trip = watchdog.check(int(0.2 * NS_PER_S))
    assert trip is not None and "since arming" in trip.detail


def test_divergence_trips_on_bound_and_non_finite() -> None:
    watchdog = DivergenceWatchdog("model", 1e3)
    assert watchdog.check(np.array([1.0, -999.0]), 0) is None
    trip = watchdog.check(np.array([1.0, -1001.0]), 7 * MS)
    assert trip is not None and "1001" in trip.detail and trip.stamp_ns == 7 * MS
    other = DivergenceWatchdog("model", 1e3)
    assert other.check(np.array([np.nan, 0.0]), 0) is not None
    assert DivergenceWatchdog("m", 1.0).check(np.zeros(2), 0, diverged=True) is not None


def test_overrun_single_long_cycle_and_late_fraction() -> None:
    watchdog = OverrunWatchdog("loop", 0.001, 0.05)
    t = 0
    for _ in range(100):
        t += MS
        assert watchdog.tick(t) is None
    t += 60 * MS
    trip = watchdog.tick(t)
    assert trip is not None and "60.0 ms" in trip.detail and "budget 50 ms" in trip.detail
    late = OverrunWatchdog("loop", 0.001, 0.05, window=100, max_late_fraction=0.2)
    t = 0
    tripped_at = None
    for k in range(200):
        t += 2 * MS if k % 4 == 0 else MS  # 25 % late
        if late.tick(t) is not None and tripped_at is None:
            tripped_at = k
    assert tripped_at is not None and tripped_at >= 100, tripped_at
    with pytest.raises(ConfigError, match="max_interval_s"):
        OverrunWatchdog("loop", 0.001, 0.0005)


def test_overrun_counts_skipped_timer_slots_not_late_ticks() -> None:
    watchdog = OverrunWatchdog("loop", 0.001, 0.5)
    # tick times (us) of a 1 ms timer: 2.4 is late (slot 2 kept), 3 is skipped (4.0 is slot 4),
    # 5 is skipped, 7 and 8 skipped (9.0), then 11..19 skipped (20.0)
    ticks_us = [0, 1000, 2400, 4000, 6400, 9000, 10_000, 20_000]
    skipped = [0, 0, 0, 1, 2, 4, 4, 13]  # slots floor(t / 1 ms) + 1 so far minus ticks so far
    for k, (t_us, expected) in enumerate(zip(ticks_us, skipped, strict=True)):
        watchdog.tick(t_us * 1000)
        assert watchdog.missed_cycles == expected, (k, watchdog.missed_cycles)
    assert watchdog.late_cycles == 4  # intervals 1.6, 2.4, 2.6 and 10 ms; 1.4 ms is not late
    watchdog.restart()  # a pause is not a miss; the count goes on from there
    watchdog.tick(100_000_000)
    watchdog.tick(100_000_000 + 3_000_000)
    assert watchdog.missed_cycles == 13 + 2


def test_tracking_needs_consecutive_samples() -> None:
    watchdog = TrackingWatchdog((0.01, 0.1), n_consecutive=3)
    assert watchdog.check((0.0, 0.0), (0.02, 0.0), 0) is None
    assert watchdog.check((0.0, 0.0), (0.0, 0.0), 1) is None  # the count restarts
    assert watchdog.check((0.0, 0.0), (0.02, 0.0), 2) is None
    assert watchdog.check((0.0, 0.0), (0.02, 0.0), 3) is None
    trip = watchdog.check((0.0, 0.0), (0.02, 0.0), 4)
    assert trip is not None and "heave" in trip.subject and "0.02 m" in trip.detail
    pitch = TrackingWatchdog((0.01, 0.1), n_consecutive=1)
    assert pitch.check((0.0, 0.0), (0.0, math.nan), 0) is not None


def test_target_violation_names_axis_and_bound() -> None:
    zero = (0.0, 0.0)
    assert target_violation(LIMITS, zero, zero, zero) == ""
    assert "stroke" in target_violation(LIMITS, (0.2, 0.0), zero, zero)
    assert "non-finite" in target_violation(LIMITS, (math.nan, 0.0), zero, zero)
    assert "pitch target velocity" in target_violation(LIMITS, zero, (0.0, 4.0), zero)
    assert "acceleration" in target_violation(LIMITS, zero, zero, (30.0, 0.0))
    assert "cannot stop" in target_violation(LIMITS, (0.099, 0.0), (0.9, 0.0), zero)


def test_worst_case_stop_bounds_every_sampled_stop() -> None:
    rng = np.random.default_rng(3)
    for lim in LIMITS:
        worst = worst_case_stop_s(lim)
        assert 0.0 < worst < 0.15, f"worst-case stop {worst} s"
        for _ in range(200):
            v = rng.uniform(-1, 1) * lim.max_velocity
            a = rng.uniform(-1, 1) * lim.max_acceleration
            if abs(v) + a * a / (2 * lim.max_jerk) > lim.max_velocity:
                continue
            stop = StopTrajectory((lim, lim), (0.0, 0.0), (v, v), (a, a))
            assert stop.duration_s <= worst + 1e-12, (v, a, stop.duration_s, worst)


def test_stop_trajectory_is_jerk_limited_and_ends_at_rest() -> None:
    dt = 0.001
    stop = StopTrajectory(LIMITS, (0.05, 0.1), (0.8, -2.0), (10.0, 50.0))
    out = np.zeros((3, 2))
    previous = stop.at(0.0, out).copy()
    for k in range(1, 200):
        state = stop.at(k * dt, out).copy()
        for i, lim in enumerate(LIMITS):
            jerk = abs(state[2, i] - previous[2, i]) / dt
            assert jerk <= lim.max_jerk * (1 + ENVELOPE_RTOL), (k, i, jerk)
            assert abs(state[1, i]) <= lim.max_velocity and abs(state[2, i]) <= lim.max_acceleration
            assert lim.stroke_min <= state[0, i] <= lim.stroke_max
        previous = state
    assert np.all(previous[1:] == 0.0), previous
