"""The envelope guard and the platform's command hold (sim_core.run.guard, sim_core.run.hold).

References are closed forms of the jerk-limited stop: from ``(v0, a0 = 0)`` with jerk ``J`` and
``sqrt(J v0) <= A`` the stop is a triangle of the acceleration, duration ``T = 2 sqrt(v0 / J)``,
distance ``v0 T / 2``; from ``(v0 > 0, a0)`` the acceleration ramps at ``-J`` to ``-a_p`` and back,
``a_p = sqrt(J v0 + a0^2 / 2)`` (the velocity lost, ``(a0^2 / 2 + a_p^2) / J``, is ``v0``); and
the constant-acceleration extrapolation ``p + v dt + a dt^2 / 2``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.errors import ConfigError
from sim_core.loop.platform_config import AxisLimits
from sim_core.loop.setpoints import SetpointCommand, SetpointConfig
from sim_core.run.guard import GuardConfig, GuardStatus, SetpointGuard, SetpointReport, nan_target
from sim_core.run.hold import CommandHold, HoldConfig, HoldStatus, age_s
from sim_core.run.watchdog import target_violation

DT = 0.001
LIMITS = (AxisLimits.heave_default(), AxisLimits.pitch_default())
V0 = 0.05
"""Heave ramp velocity (m/s): sqrt(J v0) = 7.1 m/s^2 < A = 20 m/s^2, a triangle stop."""


def ramp(t_s: float) -> np.ndarray:
    """Heave at constant velocity V0, pitch at rest."""
    target = np.zeros((3, 2))
    target[0, 0], target[1, 0] = V0 * t_s, V0
    return target


def tracking_guard(n_steps: int = 200, **config: float) -> SetpointGuard:
    guard = SetpointGuard(SetpointConfig(), LIMITS, DT, GuardConfig(**config))
    for k in range(n_steps):
        guard.step(k * DT, ramp((k + 1) * DT))
    return guard


def triangle_stop(p: float, v: float, a: float, jerk: float) -> tuple[float, float]:
    """Duration and end position of the stop from ``(p, v > 0, a)`` (module docstring)."""
    peak = math.sqrt(jerk * v + 0.5 * a * a)
    duration = (a + 2 * peak) / jerk
    end = p
    for j, t in ((-jerk, (a + peak) / jerk), (jerk, peak / jerk)):
        end += v * t + a * t * t / 2 + j * t**3 / 6
        v, a = v + a * t + j * t * t / 2, a + j * t
    return duration, end


def test_a_nonfinite_target_brakes_at_once_along_the_closed_form_stop() -> None:
    guard = tracking_guard()
    setpoint, _ = guard.step(0.199, ramp(0.2))
    p0, v0, a0 = setpoint[0, 0], setpoint[1, 0], setpoint[2, 0]
    assert v0 == pytest.approx(V0, rel=0.02), "the ramp is not tracked"
    setpoint, status = guard.step(0.2, nan_target())
    assert status == GuardStatus.TRIPPED and "non-finite" in guard.fault, guard.fault
    assert "t = 0.200000 s" in guard.fault and guard.mode is SetpointCommand.BRAKE
    assert setpoint[1, 0] < v0, "the tick of the trip does not brake"
    jerk = LIMITS[0].max_jerk * (1 - SetpointConfig().limit_margin)  # the planning jerk
    stop_s, end_m = triangle_stop(p0, v0, a0, jerk)
    for k in range(1, 100):
        setpoint, status = guard.step(0.2 + k * DT, ramp(1.0))  # targets are ignored now
        assert status == GuardStatus.TRIPPED
    assert guard.at_rest and np.all(setpoint[1:] == 0.0)
    assert setpoint[0, 0] == pytest.approx(end_m, abs=1e-12), "stop end position (m)"
    assert abs(guard.last_stop_s - stop_s) <= DT + 1e-12, (guard.last_stop_s, stop_s)
    assert guard.report().last_stop_s == guard.last_stop_s


def test_a_target_beyond_the_stroke_trips_with_axis_bound_and_time() -> None:
    guard = tracking_guard()
    target = ramp(0.2)
    target[0, 0] = 0.15
    _, status = guard.step(0.2, target)
    assert status == GuardStatus.TRIPPED
    assert "heave target position 0.15 m outside the stroke [-0.1, 0.1] m" in guard.fault
    assert guard.fault.startswith("envelope guard at t = 0.200000 s")
    first = guard.fault
    guard.step(0.201, nan_target())
    assert guard.fault == first, "the first reason is latched"
    guard.command("track")
    assert guard.fault == "" and guard.step(0.202, ramp(0.203))[1] == GuardStatus.OK


def test_a_refused_message_trips_with_its_problem() -> None:
    guard = tracking_guard(20)
    guard.refuse("joint names ['a', 'b']")
    guard.step(0.02, nan_target())
    assert "target refused: joint names ['a', 'b']" in guard.fault


def test_stale_targets_repeat_the_last_then_trip_after_the_timeout() -> None:
    guard = tracking_guard(101, target_timeout_s=0.01)  # last target at t = 0.100 s
    for k in range(101, 111):  # ages 0.001 .. 0.010 s: not beyond the timeout
        _, status = guard.step(k * DT, None)
        assert status == GuardStatus.OK, k
    _, status = guard.step(0.111, None)
    assert status == GuardStatus.TRIPPED and guard.fault.startswith("target stale"), guard.fault
    assert "at t = 0.111000 s" in guard.fault and "timeout 0.01 s" in guard.fault


def test_a_commanded_stop_is_stopping_not_a_fault_and_reports_rest() -> None:
    guard = tracking_guard()
    guard.command("brake")
    statuses = {guard.step(0.2 + k * DT, ramp(1.0))[1] for k in range(60)}
    assert statuses == {GuardStatus.STOPPING} and guard.fault == ""
    report = SetpointReport.from_values({k: str(v) for k, v in guard.report().values().items()})
    assert report == guard.report() and report.at_rest and report.command == "brake"


def test_a_stopping_time_shorter_than_the_envelope_needs_is_refused() -> None:
    # worst case, heave: from (V, A) = (1 m/s, 20 m/s^2), J = 1000 m/s^3 the acceleration ramps
    # to -A in 2 A / J = 0.04 s (no net change of v), holds for (V - A^2 / 2J) / A = 0.04 s and
    # ramps back in A / J = 0.02 s: 0.1 s; pitch (3, 100, 5000): 0.04 + 0.02 + 0.02 = 0.08 s
    with pytest.raises(ConfigError, match=r"stopping_time_s = 0.05 s: .* 0.1000 s"):
        SetpointGuard(SetpointConfig(), LIMITS, DT, GuardConfig(stopping_time_s=0.05))


# --- the command hold ----------------------------------------------------------------------------


def moving() -> np.ndarray:
    return np.array([[0.01, 0.02], [0.1, -0.2], [2.0, 1.0]])


def test_on_time_setpoints_pass_unchanged_and_late_ones_are_extrapolated() -> None:
    hold = CommandHold(LIMITS, DT, HoldConfig(late_setpoint_extrapolation_s=0.005))
    hold.setpoint(moving())
    command, status = hold.step(0.0, 0.0)
    assert status == HoldStatus.OK and np.array_equal(command, moving())
    command, status = hold.step(0.001, 0.002)
    p, v, a = moving()
    assert status == HoldStatus.LATE and hold.late_setpoints == 1
    np.testing.assert_allclose(command[0], p + v * 0.002 + 0.5 * a * 0.002**2, rtol=0, atol=1e-15)
    np.testing.assert_allclose(command[1], v + a * 0.002, rtol=0, atol=1e-15)
    hold.setpoint(moving())
    command, _ = hold.step(0.002, 0.006)  # older than the extrapolation limit: held as it is
    assert np.array_equal(command, moving())


def test_stale_setpoints_hold_along_the_closed_form_stop_and_ignore_later_ones() -> None:
    hold = CommandHold(LIMITS, DT, HoldConfig(setpoint_timeout_s=0.01))
    start = np.zeros((3, 2))
    start[0, 0], start[1, 0] = 0.02, V0
    hold.setpoint(start)
    for k in range(11):  # ages up to 0.010 s: within the timeout
        assert hold.step(k * DT, 0.0)[1] == HoldStatus.OK
    command, status = hold.step(0.011, 0.0)
    assert status == HoldStatus.HOLDING and "holding" in hold.reason
    assert "no setpoint for 0.011 s (timeout 0.01 s, at t = 0.011000 s)" in hold.reason
    stop_s = 2.0 * math.sqrt(V0 / LIMITS[0].max_jerk)
    hold.setpoint(ramp(1.0))  # ignored while holding
    for k in range(12, 60):
        command, _ = hold.step(k * DT, 0.0)
    assert np.all(command[1:] == 0.0)
    assert command[0, 0] == pytest.approx(0.02 + V0 * stop_s / 2, abs=1e-12)
    hold.reset()
    assert not hold.holding and np.all(hold.step(0.0, 0.0)[0] == 0.0)


def test_age_of_a_setpoint() -> None:
    assert age_s(5_000_000, 3_000_000) == pytest.approx(0.002)
    assert age_s(5_000_000, 5_000_000) == 0.0 and age_s(5_000_000, -1) == 0.0


def _one_target(axis: int, p: float, v: float, a: float) -> SetpointGuard:
    """A guard at rest given one target (``p, v, a`` on ``axis``) for three ticks."""
    guard = SetpointGuard(SetpointConfig(), LIMITS, DT)
    target = np.zeros((3, 2))
    target[:, axis] = (p, v, a)
    for k in range(3):
        guard.step(k * DT, target)
    return guard


# Ramping an acceleration a to zero at the jerk limit J adds a |a| / (2 J) to the velocity (the
# integral of the ramp), so a target (v, a) may be tracked only if |v| + a^2 / (2 J) <= V.
# heave: V 1 m/s, A 20 m/s^2, J 1000 m/s^3; pitch: V 3 rad/s, A 100 rad/s^2, J 5000 rad/s^3.
BAND = [
    # (axis, v, a, |v| + a^2 / (2 J))
    (0, 0.75, 18.0, 0.75 + 18.0**2 / 2000),  # 0.912 m/s
    (0, -0.75, -18.0, 0.75 + 18.0**2 / 2000),
    (1, 2.0, 90.0, 2.0 + 90.0**2 / 10000),  # 2.81 rad/s
]
BEYOND = [
    (0, 0.9, 18.0, 0.9 + 18.0**2 / 2000),  # 1.062 m/s
    (0, -0.9, 18.0, 0.9 + 18.0**2 / 2000),
    (1, 2.3, 90.0, 2.3 + 90.0**2 / 10000),  # 3.11 rad/s
]


@pytest.mark.parametrize(("axis", "v", "a", "needed"), BAND)
def test_a_target_whose_acceleration_ramp_stays_below_v_max_is_tracked(axis, v, a, needed) -> None:
    """|v| + a^2 / (2 J) below V (though |v| + a^2 / J is beyond it): no trip."""
    limit = LIMITS[axis].max_velocity
    assert needed < limit < abs(v) + a * a / LIMITS[axis].max_jerk  # the band the case is in
    guard = _one_target(axis, 0.0, v, a)
    assert guard.fault == "", guard.fault
    zero = (0.0, 0.0)
    velocity, acceleration = [0.0, 0.0], [0.0, 0.0]
    velocity[axis], acceleration[axis] = v, a
    assert target_violation(LIMITS, zero, velocity, acceleration) == ""


@pytest.mark.parametrize(("axis", "v", "a", "needed"), BEYOND)
def test_a_target_whose_acceleration_ramp_exceeds_v_max_trips_the_guard(axis, v, a, needed) -> None:
    """|v| + a^2 / (2 J) beyond V: the guard brakes, saying the target would need more than V."""
    limit = LIMITS[axis].max_velocity
    assert abs(v) <= limit < needed
    guard = _one_target(axis, 0.0, v, a)
    name = ("heave", "pitch")[axis]
    assert guard.mode is SetpointCommand.BRAKE
    assert f"{name} target (v={v:g}, a={a:g}) would need more than {limit:g}" in guard.fault, (
        guard.fault
    )


def test_a_target_in_the_band_that_cannot_stop_is_blamed_on_the_stroke() -> None:
    """(0.08 m, 0.75 m/s, 18 m/s^2): velocity fine (0.912 m/s after the ramp), but its stop runs
    beyond the 0.1 m stroke (from 0.912 m/s at most 20 m/s^2 needs 0.912^2 / 40 = 0.0208 m, the
    ramp before it more, and 0.02 m are left): the reason names the stroke, not the velocity."""
    guard = _one_target(0, 0.08, 0.75, 18.0)
    assert "cannot stop inside the stroke" in guard.fault, guard.fault
