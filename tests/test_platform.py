"""Tests of the simulated heave-pitch platform (sim_core.loop.simulated_platform).

Reference values are analytic: the unit-step response of a second-order system
``x'' = wn^2 (1 - x) - 2 zeta wn x'`` from rest,
``x(t) = 1 - exp(-s t) (cos(wd t) + s / wd sin(wd t))`` with ``s = zeta wn`` and
``wd = wn sqrt(1 - zeta^2)``, and its derivatives.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_core.config.schema import from_mapping
from sim_core.errors import ConfigError
from sim_core.loop.platform_config import (
    AxisLimits,
    PlatformConfig,
    ServoAxisConfig,
    delay_periods,
)
from sim_core.loop.simulated_platform import Platform, PlatformStatus, extrapolate_command

DT = 0.001


def _quiet_servo(**changes: float | str) -> ServoAxisConfig:
    """Default servo without noise, quantization or delay, with ``changes`` applied."""
    base: dict[str, float | str] = {
        "command_interpolation": "hold",  # a true step command, as the analytic responses assume
        "delay_s": 0.0,
        "position_noise_std": 0.0,
        "velocity_noise_std": 0.0,
        "acceleration_noise_std": 0.0,
        "position_quantum": 0.0,
    }
    base.update(changes)
    return ServoAxisConfig(**base)  # type: ignore[arg-type]


def _run(platform: Platform, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray) -> tuple:
    n = pos.shape[0]
    out = np.zeros((3, n, 2))
    statuses = []
    for k in range(n):
        measured, status = platform.step(k * DT, np.stack((pos[k], vel[k], acc[k])))
        out[:, k] = measured
        statuses.append(status)
    return out[0], out[1], out[2], statuses


def _step_response(t: np.ndarray, f_hz: float, zeta: float) -> tuple[np.ndarray, ...]:
    wn = 2 * math.pi * f_hz
    s = zeta * wn
    wd = wn * math.sqrt(1 - zeta**2)
    e = np.exp(-s * t)
    x = 1 - e * (np.cos(wd * t) + s / wd * np.sin(wd * t))
    v = wn**2 / wd * e * np.sin(wd * t)
    a = wn**2 * e * (np.cos(wd * t) - s / wd * np.sin(wd * t))
    return x, v, a


def test_ideal_platform_passes_commands_through_exactly() -> None:
    rng = np.random.default_rng(1)
    n = 500
    pos = rng.uniform(-0.05, 0.05, size=(n, 2))
    vel = rng.uniform(-0.5, 0.5, size=(n, 2))
    acc = rng.uniform(-10, 10, size=(n, 2))
    platform = Platform(PlatformConfig.ideal(), DT)
    assert platform.delay_periods == (0, 0)
    p, v, a, statuses = _run(platform, pos, vel, acc)
    np.testing.assert_array_equal(p, pos)
    np.testing.assert_array_equal(v, vel)
    np.testing.assert_array_equal(a, acc)
    assert set(statuses) == {PlatformStatus.OK}


@pytest.mark.parametrize(("f_hz", "zeta"), [(40.0, 0.7), (15.0, 0.3)])
def test_servo_step_response_matches_analytic_second_order(f_hz: float, zeta: float) -> None:
    step = 1e-4  # m and rad: small enough that no limit is reached (peak acc wn^2 * step)
    servo = _quiet_servo(natural_frequency_hz=f_hz, damping_ratio=zeta)
    config = PlatformConfig(heave_servo=servo, pitch_servo=servo)
    platform = Platform(config, DT)
    n = 300
    cmd = np.full((n, 2), step)
    p, v, a, statuses = _run(platform, cmd, np.zeros((n, 2)), np.zeros((n, 2)))
    t = (np.arange(n) + 1) * DT  # the output of step k is the state at the end of period k
    x_ref, v_ref, a_ref = _step_response(t, f_hz, zeta)
    wn = 2 * math.pi * f_hz
    for axis in range(2):  # tolerances: 1e-9 of the natural scale of each quantity
        np.testing.assert_allclose(
            p[:, axis], step * x_ref, rtol=0, atol=1e-9 * step, err_msg="position (m, rad)"
        )
        np.testing.assert_allclose(
            v[:, axis], step * v_ref, rtol=0, atol=1e-9 * step * wn, err_msg="velocity"
        )
        np.testing.assert_allclose(
            a[:, axis], step * a_ref, rtol=0, atol=1e-9 * step * wn**2, err_msg="acceleration"
        )
    assert set(statuses) == {PlatformStatus.OK}


def test_servo_delay_shifts_step_response_by_whole_periods() -> None:
    servo = _quiet_servo(delay_s=0.004)
    platform = Platform(PlatformConfig(heave_servo=servo, pitch_servo=servo), DT)
    assert platform.delay_periods == (4, 4)
    n = 100
    cmd = np.full((n, 2), 1e-4)
    p, _, _, _ = _run(platform, cmd, np.zeros((n, 2)), np.zeros((n, 2)))
    t = (np.arange(n) + 1 - 4) * DT
    x_ref, _, _ = _step_response(np.clip(t, 0, None), 40.0, 0.7)
    np.testing.assert_allclose(p[:, 0], 1e-4 * x_ref, rtol=0, atol=1e-15)


@pytest.mark.parametrize("n_delay", [1, 2, 7])
def test_pure_delay_is_exactly_n_samples(n_delay: int) -> None:
    servo = ServoAxisConfig.ideal()
    delayed = ServoAxisConfig(
        model="ideal",
        delay_s=n_delay * DT,
        position_noise_std=0.0,
        velocity_noise_std=0.0,
        acceleration_noise_std=0.0,
        position_quantum=0.0,
    )
    platform = Platform(PlatformConfig(heave_servo=delayed, pitch_servo=servo), DT)
    assert platform.delay_periods == (n_delay, 0)
    rng = np.random.default_rng(2)
    n = 200
    pos = rng.uniform(-0.05, 0.05, size=(n, 2))
    vel = rng.uniform(-0.5, 0.5, size=(n, 2))
    acc = rng.uniform(-10, 10, size=(n, 2))
    p, v, a, _ = _run(platform, pos, vel, acc)
    np.testing.assert_array_equal(p[n_delay:, 0], pos[:-n_delay, 0])
    np.testing.assert_array_equal(v[n_delay:, 0], vel[:-n_delay, 0])
    np.testing.assert_array_equal(a[n_delay:, 0], acc[:-n_delay, 0])
    np.testing.assert_array_equal(p[:n_delay, 0], 0.0)  # at rest at neutral before
    np.testing.assert_array_equal(p[:, 1], pos[:, 1])  # the undelayed axis


def test_a_period_that_is_not_a_time_is_rejected_and_a_delay_need_not_be_whole() -> None:
    config = PlatformConfig(heave_servo=_quiet_servo(delay_s=0.0025))
    for period_s in (0.0, -DT, float("nan")):
        with pytest.raises(ConfigError, match="loop period"):
            Platform(config, period_s)
    # 2.5 ms (heave) and the default 1 ms (pitch) are 5 and 2 periods of 0.5 ms
    assert Platform(config, 0.0005).delay_periods == (5, 2)
    # at 1 ms the 2.5 ms is 2 periods and half of one more, read between its samples
    # (tests/test_fractional_delay.py); the platform is built, not refused
    Platform(config, DT)
    whole, fraction = delay_periods(0.0025, DT)
    assert whole == 2 and fraction == pytest.approx(0.5)


def test_config_from_mapping_rejects_unknown_keys_and_bad_bounds() -> None:
    with pytest.raises(ConfigError, match="unknown key"):
        from_mapping(PlatformConfig, {"heave_servo": {"natural_frequency": 40.0}})
    with pytest.raises(ConfigError, match="damping_ratio"):
        from_mapping(PlatformConfig, {"pitch_servo": {"damping_ratio": -1.0}})
    config = from_mapping(PlatformConfig, {"heave_limits": {"max_velocity": 0.5}})
    assert config.heave_limits.max_velocity == 0.5
    assert config.pitch_limits == AxisLimits.pitch_default()


def _noise_only_config(seed: int) -> PlatformConfig:
    noisy = ServoAxisConfig(
        model="ideal",
        delay_s=0.0,
        position_noise_std=2e-6,
        velocity_noise_std=3e-3,
        acceleration_noise_std=0.05,
        position_quantum=0.0,
    )
    return PlatformConfig(heave_servo=noisy, pitch_servo=ServoAxisConfig.ideal(), seed=seed)


def test_noise_is_seeded_reproducible_with_specified_std() -> None:
    n = 20000
    zeros = np.zeros((n, 2))
    p1, v1, a1, _ = _run(Platform(_noise_only_config(7), DT), zeros, zeros, zeros)
    platform = Platform(_noise_only_config(7), DT)
    p2, _, a2, _ = _run(platform, zeros, zeros, zeros)
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_array_equal(a1, a2)
    platform.reset()
    p3, _, _, _ = _run(platform, zeros, zeros, zeros)
    np.testing.assert_array_equal(p1, p3)  # reset restarts the generator
    p4, _, _, _ = _run(Platform(_noise_only_config(8), DT), zeros, zeros, zeros)
    assert not np.array_equal(p1, p4)
    # std estimate of N gaussian samples has relative standard error 1/sqrt(2N) = 0.5 %
    for signal, std, name in ((p1, 2e-6, "position"), (v1, 3e-3, "velocity"), (a1, 0.05, "acc")):
        assert np.std(signal[:, 0]) == pytest.approx(std, rel=0.03), f"{name} noise std"
        assert abs(np.mean(signal[:, 0])) < 4 * std / math.sqrt(n), f"{name} noise mean"
        np.testing.assert_array_equal(signal[:, 1], 0.0)  # the noiseless axis


def test_position_is_quantized() -> None:
    servo = _quiet_servo(position_quantum=1e-5, position_noise_std=3e-6)
    platform = Platform(PlatformConfig(heave_servo=servo, pitch_servo=servo), DT)
    n = 200
    cmd = np.full((n, 2), 1.234567e-3)
    p, _, _, _ = _run(platform, cmd, np.zeros((n, 2)), np.zeros((n, 2)))
    steps = p / 1e-5
    np.testing.assert_allclose(steps, np.round(steps), rtol=0, atol=1e-6)


def test_saturation_holds_on_large_steps_and_commands_beyond_stroke() -> None:
    servo = _quiet_servo()
    config = PlatformConfig(heave_servo=servo, pitch_servo=servo)
    platform = Platform(config, DT)
    n = 2000
    cmd = np.zeros((n, 2))
    cmd[:, 0] = np.where(np.arange(n) < 1000, 0.5, -0.5)  # beyond +-0.1 m
    cmd[:, 1] = np.where(np.arange(n) < 1000, 0.2, -0.2)  # inside +-0.26 rad, large step
    p, v, a, statuses = _run(platform, cmd, np.zeros((n, 2)), np.zeros((n, 2)))
    for axis, lim in enumerate(config.limits()):
        assert p[:, axis].max() <= lim.stroke_max and p[:, axis].min() >= lim.stroke_min
        assert np.abs(v[:, axis]).max() <= lim.max_velocity
        assert np.abs(a[:, axis]).max() <= lim.max_acceleration
        # the mean acceleration over each period is within the limit too, except at the impact
        # on the hard end stop (which zeroes the velocity in one period)
        at_stop = (p[:, axis] == lim.stroke_max) | (p[:, axis] == lim.stroke_min)
        free = ~(at_stop[1:] | at_stop[:-1])
        dv = np.abs(np.diff(v[:, axis]))[free] / DT
        assert dv.max() <= lim.max_acceleration * (1 + 1e-9)
    assert p[999, 0] == pytest.approx(0.1) and p[-1, 0] == pytest.approx(-0.1)
    assert p[-1, 1] == pytest.approx(-0.2, abs=1e-6)
    assert PlatformStatus.SATURATED in statuses


def test_nonfinite_command_holds_last_finite_command() -> None:
    platform = Platform(PlatformConfig.ideal(), DT)
    platform.step(0.0, np.array([[0.01, 0.02], [0.0, 0.0], [0.0, 0.0]]))
    measured, status = platform.step(DT, np.array([[math.nan, 0.03], [0.0, math.inf], [0.0, 0.0]]))
    assert status is PlatformStatus.NONFINITE_COMMAND
    assert np.all(np.isfinite(measured))
    np.testing.assert_array_equal(measured[0], [0.01, 0.02])


def test_linear_command_interpolation_tracks_a_ramp_exactly_with_feedforward() -> None:
    # With k_v = k_a = 1 the tracking error obeys e'' + 2 zeta wn e' + wn^2 e = 0 for a command
    # ramping inside each period, so after the start transient (e^(-zeta wn t) ~ 1e-15 after
    # 0.2 s at 40 Hz) a constant-velocity ramp is followed exactly; holding each command over
    # the period instead leaves a periodic error of the order of v dt.
    n, speed = 400, 0.05
    t = (np.arange(n) + 1) * DT
    pos = np.column_stack([speed * t, -speed * t])
    vel = np.column_stack([np.full(n, speed), np.full(n, -speed)])
    errors = {}
    for mode in ("linear", "hold"):
        servo = _quiet_servo(
            command_interpolation=mode, velocity_feedforward=1.0, acceleration_feedforward=1.0
        )
        platform = Platform(PlatformConfig(heave_servo=servo, pitch_servo=servo), DT)
        p, v, _, _ = _run(platform, pos, vel, np.zeros((n, 2)))
        errors[mode] = (
            np.max(np.abs(p[-100:] - pos[-100:])),
            np.max(np.abs(v[-100:] - vel[-100:])),
        )
    assert errors["linear"][0] < 1e-12 and errors["linear"][1] < 1e-10, errors
    assert errors["hold"][0] > 1e-6, errors


def test_late_setpoint_extrapolation_follows_a_jerk_limited_motion() -> None:
    # a constant-jerk motion p(t) = p0 + v0 t + a0 t^2 / 2 + j t^3 / 6 per axis: carrying its
    # state at t0 over dt by constant acceleration misses p by exactly j dt^3 / 6, v by j dt^2 / 2
    jerk = np.array([80.0, 400.0])
    p0, v0, a0 = np.array([0.01, -0.02]), np.array([0.1, 0.5]), np.array([-2.0, 9.0])
    t0, dt = 0.013, 0.001

    def state(t: float) -> np.ndarray:
        return np.array(
            [
                p0 + v0 * t + a0 * t**2 / 2 + jerk * t**3 / 6,
                v0 + a0 * t + jerk * t**2 / 2,
                a0 + jerk * t,
            ]
        )

    limits = PlatformConfig().limits()
    out = extrapolate_command(state(t0), dt, limits, np.empty((3, 2)))
    exact = state(t0 + dt)
    np.testing.assert_allclose(exact[0] - out[0], jerk * dt**3 / 6, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(exact[1] - out[1], jerk * dt**2 / 2, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(exact[2] - out[2], jerk * dt, rtol=1e-9)
    held = extrapolate_command(state(t0), 0.0, limits, np.empty((3, 2)))
    np.testing.assert_array_equal(held, state(t0))


def test_late_setpoint_extrapolation_stays_in_the_stroke() -> None:
    heave, pitch = PlatformConfig().limits()
    setpoint = np.array([[heave.stroke_max - 1e-4, pitch.stroke_min + 1e-4], [0.5, -2.0], [0, 0]])
    out = extrapolate_command(setpoint, 0.002, (heave, pitch), np.empty((3, 2)))
    assert out[0, 0] == heave.stroke_max and out[0, 1] == pitch.stroke_min
    with pytest.raises(ValueError, match="dt_s"):
        extrapolate_command(setpoint, -1e-3, (heave, pitch), out)
