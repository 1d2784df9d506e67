"""The command stage asks only for motion inside the platform's velocity and acceleration limits
(module docstring of :mod:`sim_core.loop.compensation.command`): a drive cannot follow more, it
saturates and falls behind. Checked against the closed form of the motion ruckig plans at the
limit (accelerate, then cruise)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim_core.loop.assumed_platform import AssumedPlatform
from sim_core.loop.compensation.command import CommandCompensator, CommandStatus
from sim_core.loop.compensation.config import CompensationConfig
from sim_core.loop.platform_config import AxisLimits, PlatformConfig, ServoAxisConfig
from sim_core.loop.simulated_platform import Platform

DT = 0.001
DELAY_S = 0.012
V_MAX = 0.3
A_MAX = 15.0


def _platform() -> PlatformConfig:
    """A pure 12 ms delay (measured = command 12 periods old) with servo_hydraulic's heave
    limits, 0.3 m/s and 15 m/s^2."""
    axis = dataclasses.replace(ServoAxisConfig.ideal(), delay_s=DELAY_S)
    limits = AxisLimits(max_velocity=V_MAX, max_acceleration=A_MAX)
    return PlatformConfig(heave_servo=axis, pitch_servo=axis, heave_limits=limits)


def _stage(platform: PlatformConfig) -> CommandCompensator:
    comp = CompensationConfig(delay="extrapolation")
    return CommandCompensator(comp, AssumedPlatform.from_platform(platform), platform.limits())


def test_extrapolated_velocity_is_held_at_the_limit() -> None:
    """x = 10 mm, v = 0.25 m/s, a = 10 m/s^2 over 12 ms: the segment reaches 0.3 m/s after
    5 ms and cruises for 7 ms: 10 + 5 (0.25 + 0.025) + 7 x 0.3 = 13.475 mm, 0.3 m/s, 0 m/s^2
    (the quadratic would give 13.72 mm and 0.37 m/s)."""
    stage = _stage(_platform())
    setpoint = np.array([[0.010, 0.0], [0.25, 0.0], [10.0, 0.0]])
    command, status = stage.step(0.0, setpoint)
    assert status == CommandStatus.CLIPPED
    assert command[:, 0] == pytest.approx([0.013475, 0.3, 0.0], rel=1e-12, abs=1e-15)
    setpoint[:, 0] = (-0.010, -0.25, -10.0)  # the same, downwards
    command, _ = stage.step(0.0, setpoint)
    assert command[:, 0] == pytest.approx([-0.013475, -0.3, 0.0], rel=1e-12, abs=1e-15)


def test_acceleration_beyond_the_limit_is_clipped() -> None:
    stage = _stage(_platform())
    command, status = stage.step(0.0, np.array([[0.0, 0.0], [0.0, 0.0], [20.0, 0.0]]))
    assert status == CommandStatus.CLIPPED
    # 15 m/s^2 for 12 ms: 0.18 m/s, 1.08 mm
    assert command[:, 0] == pytest.approx([0.5 * A_MAX * DELAY_S**2, A_MAX * DELAY_S, A_MAX])


def test_inside_the_envelope_the_stage_is_the_quadratic() -> None:
    stage = _stage(_platform())
    command, status = stage.step(0.0, np.array([[0.01, 0.0], [0.1, 0.0], [2.0, 0.0]]))
    assert status == CommandStatus.OK
    t = DELAY_S
    expected = [0.01 + 0.1 * t + 0.5 * 2.0 * t * t, 0.1 + 2.0 * t, 2.0]
    assert command[:, 0] == pytest.approx(expected, rel=1e-15)


def _profile(t_s: float, start_s: float = 0.05, a: float = 5.0) -> tuple[float, float, float]:
    """Rest until ``start_s``, then ``a`` up to ``V_MAX``, then cruise: (x, v, a) at ``t_s``."""
    t = t_s - start_s
    t_reach = V_MAX / a
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t < t_reach:
        return 0.5 * a * t * t, a * t, a
    return 0.5 * a * t_reach**2 + V_MAX * (t - t_reach), V_MAX, 0.0


def test_delayed_platform_follows_accelerate_then_cruise_on_time_and_inside_the_limit() -> None:
    """Setpoint of tick k = the profile at t_(k+1); behind the 12 ms delay the measured motion is
    the profile on time (exact: the held-at-the-limit extrapolation is the profile's own future)
    from one delay after the start on,
    and the commanded velocity never exceeds 0.3 m/s. The plain quadratic ran 0.36 mm ahead and
    asked for 0.36 m/s at the corner."""
    platform = _platform()
    stage, plant = _stage(platform), Platform(platform, DT)
    setpoint = np.zeros((3, 2))
    errors, velocities = [], []
    for k in range(300):
        setpoint[:, 0] = _profile((k + 1) * DT)
        command, _ = stage.step(k * DT, setpoint)
        velocities.append(float(command[1, 0]))
        measured, _ = plant.step(k * DT, command)
        errors.append(abs(float(measured[0, 0]) - _profile((k + 1) * DT)[0]))
    assert max(velocities) <= V_MAX
    assert max(velocities) == pytest.approx(V_MAX)
    # from one delay after the start (the start itself is a jump in acceleration, unforeseeable)
    after = errors[round((0.05 + DELAY_S) / DT) :]
    assert max(after) <= 1e-12, f"position error {max(after):.3g} m"
