"""sim_core.ticks.platform_ticks: when the platform ticks in lockstep and the times of a tick."""

from __future__ import annotations

import pytest

from sim_core.ticks.platform_ticks import PlatformTicks

T = 1_000_000  # 1 ms loop period, ns
S = 1_000_000_000


def test_lockstep_ticks_wait_for_the_clock_and_the_setpoint_of_the_last_tick() -> None:
    ticks = PlatformTicks(T)
    assert ticks.due() is None  # no /clock yet
    ticks.clock(5 * T, 0)
    assert ticks.due() == 5 * T  # tick 0 on the first /clock, at its time
    ticks.start(5 * T, 0)
    ticks.done(5 * T, 0)
    ticks.clock(6 * T, 0)
    assert ticks.due() is None  # the setpoint of t_0 is not in
    ticks.setpoint(5 * T)
    assert ticks.due() == 6 * T
    ticks.start(6 * T, 0)
    ticks.done(6 * T, 0)
    ticks.setpoint(6 * T)
    assert ticks.due() is None  # /clock has not reached t_2
    ticks.clock(7 * T, 0)
    assert ticks.due() == 7 * T and ticks.k == 2


def test_the_first_state_is_sent_again_only_on_a_resent_clock_after_a_long_wait() -> None:
    ticks = PlatformTicks(T, republish_after_s=1.0)
    ticks.clock(0, 0)
    ticks.start(0, 10 * S)
    ticks.done(0, 10 * S)  # tick 0 published at steady 10 s
    assert not ticks.clock(0, 11 * S)  # re-sent, but only 1 s waited
    assert ticks.clock(0, 11 * S + 1)  # re-sent after more than 1 s
    assert not ticks.clock(T, 12 * S)  # a new time, not a re-send
    ticks.setpoint(0)
    assert not ticks.clock(T, 13 * S)  # the first state was answered


def test_run_time_and_setpoint_age_of_a_tick() -> None:
    ticks = PlatformTicks(T)
    assert ticks.run_ns(7 * S) == 0  # before the run's first tick
    assert ticks.start(100 * T, 3 * S) == (0.0, 0.0)  # run time from the first tick's stamp
    ticks.done(100 * T, 3 * S)
    ticks.setpoint(100 * T)
    run_time_s, age_s = ticks.start(101 * T, 0)
    assert run_time_s == pytest.approx(1e-3) and age_s == 0.0  # answers the previous tick
    ticks.done(101 * T, 0)
    run_time_s, age_s = ticks.start(102 * T, 0)  # no setpoint for t_1: it is one period old
    assert run_time_s == pytest.approx(2e-3) and age_s == pytest.approx(1e-3)
    assert ticks.run_ns(3 * S + 5) == 5
    ticks.begin()  # a new run: its time starts at its next tick
    assert ticks.start(500 * T, 9 * S)[0] == 0.0 and ticks.run_ns(10 * S) == S
    ticks.clear()
    assert ticks.k == 0 and ticks.due() is None
