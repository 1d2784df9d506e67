"""Tests of the guarded ruckig setpoint generator (sim_core.loop.setpoints).

The envelope is checked at every sample: positions inside the stroke, |v| <= V and |a| <= A
exactly, finite-difference jerk |a_k+1 - a_k| / dt <= J (1 + ENVELOPE_RTOL), no NaN, and
position, velocity and acceleration consistent with each other (nothing clipped). The
closed-form stop is checked against ruckig's own velocity interface (an independent solver).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable

import numpy as np
import pytest
from ruckig import ControlInterface, InputParameter, Ruckig, RuckigError, Trajectory

from sim_core.errors import ConfigError
from sim_core.loop.platform_config import AxisLimits
from sim_core.loop.setpoints import (
    ENVELOPE_RTOL,
    SetpointCommand,
    SetpointConfig,
    SetpointGenerator,
    SetpointStatus,
)
from sim_core.loop.stop import stop_duration, stop_range, stop_segments, stop_state_at

DT = 0.001
CONFIG = SetpointConfig()
LIMITS = (AxisLimits.heave_default(), AxisLimits.pitch_default())

Target = tuple[np.ndarray, np.ndarray, np.ndarray]


def _run(
    generator: SetpointGenerator, n: int, target: Callable[[int], Target]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, Counter[SetpointStatus]]:
    """Run ``n`` updates; returns positions, velocities, accelerations (n + 1, 2), statuses."""
    p = np.zeros((n + 1, 2))
    v = np.zeros((n + 1, 2))
    a = np.zeros((n + 1, 2))
    heave, pitch = generator._axes  # first row: the state before the first update
    p[0], v[0], a[0] = (heave.p, pitch.p), (heave.v, pitch.v), (heave.a, pitch.a)
    statuses: Counter[SetpointStatus] = Counter()
    for k in range(n):
        setpoint, status = generator.step(k * DT, np.stack(target(k)))
        p[k + 1], v[k + 1], a[k + 1] = setpoint
        statuses[status] += 1
    return p, v, a, statuses


def _assert_envelope(
    p: np.ndarray, v: np.ndarray, a: np.ndarray, limits: tuple[AxisLimits, ...] = LIMITS
) -> None:
    assert np.all(np.isfinite(p)) and np.all(np.isfinite(v)) and np.all(np.isfinite(a))
    for i, lim in enumerate(limits):
        assert p[:, i].max() <= lim.stroke_max, f"axis {i}: position {p[:, i].max()} > stroke"
        assert p[:, i].min() >= lim.stroke_min, f"axis {i}: position {p[:, i].min()} < stroke"
        assert np.abs(v[:, i]).max() <= lim.max_velocity, f"axis {i}: |v| above limit"
        assert np.abs(a[:, i]).max() <= lim.max_acceleration, f"axis {i}: |a| above limit"
        jerk = np.abs(np.diff(a[:, i])) / DT
        assert jerk.max() <= lim.max_jerk * (1 + ENVELOPE_RTOL), (
            f"axis {i}: finite-difference jerk {jerk.max()} > {lim.max_jerk} (rtol 1e-9)"
        )
        # kinematic consistency (no clipped or teleported samples): with a jerk bounded by J the
        # trapezoidal increments are exact up to J dt^2 (velocity) and J dt^3 (position)
        dv = np.diff(v[:, i]) - 0.5 * (a[1:, i] + a[:-1, i]) * DT
        dp = np.diff(p[:, i]) - 0.5 * (v[1:, i] + v[:-1, i]) * DT
        assert np.abs(dv).max() <= lim.max_jerk * DT**2, f"axis {i}: v inconsistent with a"
        assert np.abs(dp).max() <= lim.max_jerk * DT**3, f"axis {i}: p inconsistent with v"


def _sine(amplitude: np.ndarray, f_hz: float) -> Callable[[int], Target]:
    """Target ``amplitude sin(2 pi f t)`` per axis with its exact rate and acceleration."""
    w = 2 * math.pi * f_hz

    def target(k: int) -> Target:
        t = k * DT
        return (
            amplitude * math.sin(w * t),
            amplitude * w * math.cos(w * t),
            -amplitude * w * w * math.sin(w * t),
        )

    return target


def _constant(pos: tuple[float, float]) -> Callable[[int], Target]:
    target = (np.array(pos), np.zeros(2), np.zeros(2))
    return lambda k: target


def test_constant_reachable_target_is_reached_exactly() -> None:
    generator = SetpointGenerator(CONFIG, LIMITS, DT)
    p, v, a, statuses = _run(generator, 1500, _constant((0.05, -0.2)))
    _assert_envelope(p, v, a)
    np.testing.assert_allclose(p[-1], [0.05, -0.2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v[-1], 0.0, atol=1e-12)
    np.testing.assert_allclose(a[-1], 0.0, atol=1e-9)
    assert set(statuses) == {SetpointStatus.OK}


def test_smooth_moving_target_is_tracked() -> None:
    w = 2 * math.pi * 2.0  # 2 Hz; amplitudes well inside the envelope
    amp = np.array([0.03, 0.1])
    target = _sine(amp, 2.0)
    generator = SetpointGenerator(CONFIG, LIMITS, DT)
    p, v, a, statuses = _run(generator, 3000, target)
    _assert_envelope(p, v, a)
    t = np.arange(3000) * DT
    wanted = np.outer(np.sin(w * t), amp)
    error = np.abs(p[1:] - wanted)[1000:]  # after the start transient
    # the setpoint after update k is the state one period on: error below one period of motion
    assert np.all(error.max(axis=0) < amp * w * DT), f"tracking error {error.max(axis=0)}"
    assert set(statuses) == {SetpointStatus.OK}


def _garbage_targets(seed: int, n: int) -> list[Target]:
    """NaN, Inf, 1e9, random steps, stale repeats, sign flips, tiny jitter, partial NaN."""
    rng = np.random.default_rng(seed)
    scale = np.array([[0.2, 0.4], [2.0, 5.0], [40.0, 200.0]])
    current = np.zeros((3, 2))
    out = []
    for _ in range(n):
        r = rng.random()
        if r < 0.02:
            current = np.full((3, 2), np.nan)
        elif r < 0.04:
            current = np.inf * rng.choice([-1.0, 1.0], size=(3, 2))
        elif r < 0.08:
            current = 1e9 * rng.choice([-1.0, 1.0], size=(3, 2))
        elif r < 0.20:
            current = rng.normal(size=(3, 2)) * scale
        elif r < 0.28:
            current = rng.uniform(-1, 1, size=(3, 2)) * scale * np.array([[0.4], [0.1], [0.0]])
        elif r < 0.34:
            current = -current
        elif r < 0.40:
            current = current + rng.normal(size=(3, 2)) * 1e-10
        elif r < 0.43:
            current = current.copy()
            current[rng.integers(3), rng.integers(2)] = np.nan
        # otherwise: stale, the same target again
        out.append((current[0].copy(), current[1].copy(), current[2].copy()))
    return out


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_garbage_targets_never_leave_the_envelope(seed: int) -> None:
    n = 4000
    targets = _garbage_targets(seed, n)
    generator = SetpointGenerator(CONFIG, LIMITS, DT)
    p, v, a, statuses = _run(generator, n, lambda k: targets[k])
    _assert_envelope(p, v, a)
    assert statuses[SetpointStatus.NONFINITE_INPUT] > 0
    assert statuses[SetpointStatus.CLAMPED] > 0


def test_target_beyond_stroke_stops_at_the_stroke_without_overshoot() -> None:
    def ramp(k: int) -> Target:  # moves through the upper end at 95 % of the velocity limit
        return np.array([-0.05 + 0.95 * k * DT, 0.0]), np.array([0.95, 0.0]), np.zeros(2)

    generator = SetpointGenerator(CONFIG, LIMITS, DT)
    p, v, a, statuses = _run(generator, 800, ramp)
    _assert_envelope(p, v, a)
    assert p[-1, 0] == pytest.approx(LIMITS[0].stroke_max, abs=1e-6)
    assert v[-1, 0] == 0.0
    assert statuses[SetpointStatus.CLAMPED] > 0


class _OvershootingRuckig:
    """Fault injection: a planner whose trajectories run out through the upper stroke end."""

    def __init__(self) -> None:
        self.real = Ruckig(1, DT)

    def calculate(self, inp: InputParameter, trajectory: Trajectory) -> object:
        inp.target_position = [10.0]
        inp.target_velocity = [inp.max_velocity[0]]
        inp.target_acceleration = [0.0]
        return self.real.calculate(inp, trajectory)


class _FailingRuckig:
    """Fault injection: every calculation fails as ruckig does (RuckigError)."""

    def calculate(self, inp: InputParameter, trajectory: Trajectory) -> object:
        raise RuckigError("injected failure")


@pytest.mark.parametrize("start", [0.0, 0.08])
def test_stroke_guard_brakes_a_planner_that_would_overshoot(start: float) -> None:
    generator = SetpointGenerator(CONFIG, LIMITS, DT)
    generator.reset((start, 0.0))
    generator._axes[0].otg = _OvershootingRuckig()
    p, v, a, statuses = _run(generator, 600, _constant((0.0, 0.0)))
    _assert_envelope(p, v, a)
    assert statuses[SetpointStatus.STROKE_BRAKING] > 0
    # the guard brakes at the last moment, not early: the stop ends close to the stroke end
    assert p[:, 0].max() > LIMITS[0].stroke_max - 1e-3


def test_ruckig_failure_continues_previous_trajectory_then_stops() -> None:
    target = _sine(np.array([0.05, 0.15]), 1.0)
    generator = SetpointGenerator(CONFIG, LIMITS, DT)
    p1, v1, a1, _ = _run(generator, 400, target)
    generator._axes[0].otg = _FailingRuckig()
    generator._axes[1].otg = _FailingRuckig()
    p2, v2, a2, statuses = _run(generator, 2000, lambda k: target(400 + k))
    p, v, a = np.vstack([p1, p2[1:]]), np.vstack([v1, v2[1:]]), np.vstack([a1, a2[1:]])
    _assert_envelope(p, v, a)
    assert set(statuses) == {SetpointStatus.RUCKIG_ERROR_RECOVERED}
    assert generator.at_rest  # the previous trajectory ran out of the envelope: then it stopped


def test_tiny_step_execution_time_error_is_recovered() -> None:
    # pantor/ruckig issue 141: this input raises ErrorExecutionTimeCalculation (-110)
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0049921875], [0], [0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [0.005], [0], [0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [0.1], [2.5], [2000.0]
    with pytest.raises(RuckigError, match="error in step"):
        Ruckig(1, DT).calculate(inp, Trajectory(1))
    limits = AxisLimits(max_velocity=0.1, max_acceleration=2.5, max_jerk=2000.0)
    generator = SetpointGenerator(SetpointConfig(limit_margin=0.0), (limits, limits), DT)
    generator.reset((0.0049921875, 0.0))
    p, v, a, statuses = _run(generator, 100, _constant((0.005, 0.0)))
    _assert_envelope(p, v, a, (limits, limits))
    assert statuses[SetpointStatus.RUCKIG_ERROR_RECOVERED] >= 1
    assert p[-1, 0] == pytest.approx(0.005, abs=1e-12)


def test_brake_stops_and_holds_then_resume_tracks() -> None:
    generator = SetpointGenerator(CONFIG, LIMITS, DT)
    p1, v1, a1, _ = _run(generator, 120, _constant((0.09, 0.25)))
    assert np.all(np.abs(v1[-1]) > 0.1)  # moving fast when the brake comes
    generator.brake()
    assert generator.mode is SetpointCommand.BRAKE
    p2, v2, a2, statuses = _run(generator, 300, _constant((math.nan, 1e9)))
    p = np.vstack([p1, p2[1:]])
    _assert_envelope(p, np.vstack([v1, v2[1:]]), np.vstack([a1, a2[1:]]))
    assert set(statuses) == {SetpointStatus.BRAKING}
    assert generator.at_rest
    np.testing.assert_array_equal(p2[-1], p2[-50])  # holds
    generator.resume()
    p3, _, _, statuses = _run(generator, 1500, _constant((0.0, 0.0)))
    np.testing.assert_allclose(p3[-1], 0.0, atol=1e-12)


def test_return_to_neutral_stops_then_moves_to_zero() -> None:
    generator = SetpointGenerator(CONFIG, LIMITS, DT)
    p1, v1, a1, _ = _run(generator, 150, _constant((-0.09, 0.25)))
    generator.return_to_neutral()
    p2, v2, a2, statuses = _run(generator, 3000, _constant((0.09, -0.2)))
    p, v, a = np.vstack([p1, p2[1:]]), np.vstack([v1, v2[1:]]), np.vstack([a1, a2[1:]])
    _assert_envelope(p, v, a)
    assert set(statuses) == {SetpointStatus.RETURNING_TO_NEUTRAL}
    # first the stop: velocity keeps its sign until rest (no reversal before stopping)
    heave_v = v2[:, 0]
    first_rest = int(np.argmax(heave_v == 0.0))
    assert first_rest > 0 and np.all(heave_v[:first_rest] <= 0.0)
    assert generator.at_neutral
    # then the move to 0, on each axis from its own rest, inside the scaled (gentler) envelope
    scale = CONFIG.neutral_limit_scale
    for i, lim in enumerate(LIMITS):
        rest = int(np.flatnonzero((v2[:, i] == 0.0) & (a2[:, i] == 0.0))[0])
        move_v, move_a = v2[rest:, i], a2[rest:, i]
        assert np.abs(move_v).max() <= scale * lim.max_velocity * (1 + ENVELOPE_RTOL), i
        assert np.abs(move_a).max() <= scale * lim.max_acceleration * (1 + ENVELOPE_RTOL), i
        jerk = np.abs(np.diff(move_a)) / DT
        assert jerk.max() <= scale * lim.max_jerk * (1 + ENVELOPE_RTOL), i
        assert np.abs(move_v).max() > 0.5 * scale * lim.max_velocity, i  # it did move


def test_reset_clips_to_stroke_and_ignores_nonfinite() -> None:
    generator = SetpointGenerator(CONFIG, LIMITS, DT)
    generator.reset((5.0, math.nan))
    setpoint, _ = generator.step(0.0, np.array([[5.0, 0.0], [0.0, 0.0], [0.0, 0.0]]))
    assert setpoint[0, 0] <= LIMITS[0].stroke_max
    assert setpoint[0, 1] == 0.0


def _ruckig_stop(v0: float, a0: float, acc: float, jerk: float) -> Trajectory:
    otg = Ruckig(1, DT)
    inp = InputParameter(1)
    inp.control_interface = ControlInterface.Velocity
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [v0], [a0]
    inp.target_velocity, inp.target_acceleration = [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [1e3], [acc], [jerk]
    trajectory = Trajectory(1)
    otg.calculate(inp, trajectory)
    return trajectory


def test_closed_form_stop_matches_ruckig_velocity_interface() -> None:
    rng = np.random.default_rng(5)
    acc, jerk = 20.0, 1000.0
    for _ in range(300):
        v0 = rng.uniform(-1.0, 1.0)
        a0 = rng.uniform(-acc, acc)
        segments = stop_segments(v0, a0, acc, jerk)
        reference = _ruckig_stop(v0, a0, acc, jerk)
        assert stop_duration(segments) == pytest.approx(reference.duration, rel=1e-9, abs=1e-12)
        lo, hi = stop_range(0.0, v0, a0, segments)
        extrema = reference.position_extrema[0]
        assert lo == pytest.approx(extrema.min, abs=1e-12), f"v0={v0}, a0={a0}"
        assert hi == pytest.approx(extrema.max, abs=1e-12), f"v0={v0}, a0={a0}"
        for t in (0.0, 0.3 * reference.duration, 0.8 * reference.duration):
            p, v, a = stop_state_at(0.0, v0, a0, segments, t)
            (p_r,), (v_r,), (a_r,) = reference.at_time(t)[:3]
            assert (p, v, a) == pytest.approx((p_r, v_r, a_r), abs=1e-9)


def test_supervisor_commands_set_the_generator_mode() -> None:
    generator = SetpointGenerator(CONFIG, LIMITS, DT)
    for name, mode in (
        ("brake", SetpointCommand.BRAKE),
        ("return_to_neutral", SetpointCommand.RETURN_TO_NEUTRAL),
        ("track", SetpointCommand.TRACK),
    ):
        generator.command(name)
        assert generator.mode is mode, name
    with pytest.raises(ValueError, match="'hold'"):
        generator.command("hold")


def test_the_loop_period_is_checked_when_the_generator_is_built() -> None:
    with pytest.raises(ConfigError, match=r"period_s = 0\.0: expected > 0 s"):
        SetpointGenerator(CONFIG, LIMITS, 0.0)


class _FaultyTrajectory:
    """Fault injection: the planner's next state, fixed, whatever it was asked."""

    duration = 1.0

    def __init__(self, state: tuple[float, float, float]) -> None:
        self.state = state

    def at_time(self, t: float) -> tuple[list[float], list[float], list[float]]:
        p, v, a = self.state
        return [p], [v], [a]


class _FaultyPlanner:
    """A planner that reports success for the faulty trajectory it was given."""

    def calculate(self, inp: InputParameter, trajectory: object) -> object:
        from ruckig import Result

        return Result.Working


# (state before, the faulty planner's next state): each breaks exactly one limit of the heave
# axis (V 1 m/s, A 20 m/s^2, J 1000 m/s^3, dt 1 ms) by 0.5 % and keeps the others and the stroke;
# "stop velocity": |v| and |a| within limits, but the jerk-limited stop from there reaches
# |v| + a^2 / 2J = 0.805 + 0.2 = 1.005 m/s > V.
_ONE_LIMIT_FAULTS = {
    "velocity": ((0.0, 0.99, 0.0), (0.001, 1.005, 0.0)),
    "acceleration": ((0.0, 0.0, 20.0), (0.0, 0.02, 20.1)),
    "jerk": ((0.0, 0.0, 0.0), (0.0, 0.0005, 1.005)),
    "stop velocity": ((0.0, 0.8, 19.5), (0.001, 0.805, 20.0)),
}


@pytest.mark.parametrize("limit", list(_ONE_LIMIT_FAULTS))
def test_guard_refuses_a_planner_step_beyond_only_one_limit(limit: str) -> None:
    before, faulty = _ONE_LIMIT_FAULTS[limit]
    lim = LIMITS[0]
    p, v, a = faulty
    broken = {
        "velocity": abs(v) > lim.max_velocity,
        "acceleration": abs(a) > lim.max_acceleration,
        "jerk": abs(a - before[2]) > lim.max_jerk * DT,
        "stop velocity": abs(v) <= lim.max_velocity and abs(v) + a * a / (2 * lim.max_jerk) > 1,
    }
    assert [k for k, b in broken.items() if b] == [limit]  # the fault breaks that limit alone
    generator = SetpointGenerator(CONFIG, LIMITS, DT)
    heave = generator._axes[0]
    heave.p, heave.v, heave.a = before
    heave.otg = _FaultyPlanner()
    heave.scratch = heave.committed = _FaultyTrajectory(faulty)
    target = np.array([[0.05, 0.0], [0.5, 0.0], [0.0, 0.0]])  # rows p, v, a; columns heave, pitch
    setpoint, status = generator.step(0.0, target)
    assert status == SetpointStatus.STROKE_BRAKING, f"{limit}: the guard accepted {faulty}"
    p, v, a = setpoint[:, 0]
    assert abs(v) <= lim.max_velocity and abs(a) <= lim.max_acceleration
    assert abs(a - before[2]) <= lim.max_jerk * DT * (1 + ENVELOPE_RTOL)
    assert (p, v, a) != faulty
